"""Fast Marching planner: goal cells + the agent's map -> the next discrete action.

SemExp's deterministic local policy, rewritten (facts from Chaplot et al.'s
`envs/utils/fmm_planner.py` and `agents/sem_exp.py`):
- obstacles, and the cells where a forward step was blocked (the collision map), are
  dilated by the agent's size; unexplored cells count as free (optimistic planning);
- a small square around the agent is always free, and so is the agent's own trail, so a
  noisy map can never wall the agent in where it physically stands or has walked;
- a geodesic field is grown from the goal cells by scikit-fmm; the short-term goal is the
  cell, within `lookahead_cells` of the agent (one forward step) and in straight sight
  through free cells, where the field is lowest;
- turn toward the short-term goal until it lies within half a turn of the heading, then
  step forward; STOP once the geodesic distance to the goal is within the stop radius.

Additions for callers that must never hang: an unreachable goal gives reachable=False and
a turn (never STOP), and a counter of steps without progress flags the goal as failed.

Map convention (datagen/topdown.py): cell (row, col), rows grow with +y, cols with +x;
the agent's position is continuous in cells (centres at +0.5), its heading in degrees
counter-clockwise from +x (+col): heading 90 moves toward increasing row.
"""

from __future__ import annotations

import math
from dataclasses import dataclass

import cv2
import numpy as np

from datagen.geodesic import corner_bridges, fmm_distance
from datagen.topdown import disk_kernel
from navigator.actions import MOVE_FORWARD, STOP, TURN_LEFT, TURN_RIGHT


@dataclass(frozen=True)
class PlannerConfig:
    cell_size_m: float = 0.05
    agent_radius_m: float = 0.18
    # The agent's centre keeps this far (cell centre to cell centre) from obstacle cells.
    # 0.18 m / 5 cm + half a cell = 4.1 is the exact clearance of the ground truth's
    # traversable area; the extra 0.9 cell covers the agent sitting anywhere in its cell
    # (up to 0.71 cell from the centre), so a planned step rarely grazes a mapped wall.
    # A 0.8 m door (16 cells) keeps a 6-cell-wide passage.
    obstacle_dilation_cells: float = 5.0
    # Used when the goal is unreachable under the full dilation: map noise or a tight
    # passage between furniture may close what the agent fits through.
    fallback_dilation_cells: float = 2.0
    # Half-size of the always-free square around the agent (2 -> 5 x 5 cells): wider than
    # SemExp's 3 x 3 so that the square reaches free cells past the dilated band even when
    # the agent stands closer than its dilation radius to a wall.
    agent_clear_cells: int = 2
    lookahead_cells: int = 5  # one forward step (0.25 m)
    turn_threshold_deg: float = 15.0  # half a 30 deg turn: a turn never overshoots
    stop_radius_m: float = 0.5  # geodesic distance to the goal cells at which STOP is given
    # SemExp's collision marks: `length` cells deep, starting just past the agent's body;
    # the width grows 1, 3, 5 while the agent keeps bumping at the same spot.
    collision_length_cells: int = 2
    collision_max_width_cells: int = 5
    max_no_progress_steps: int = 30  # > two full turns in place plus a few steps
    min_progress_m: float = 0.1  # well below a forward step, well above FMM jitter
    max_goal_steps: int = 500  # hard cap per goal (an episode's length)
    unexplored_is_free: bool = True
    # Planning is cropped to the explored area, goal, agent and marks plus this margin:
    # beyond it lies only unknown (free) space, and early in an episode the crop is a
    # fraction of the 480 x 480 global map (one FMM there costs ~60 ms).
    crop_margin_cells: int = 40
    # Reuse the last FMM field for up to this many steps while the goal is the same, no
    # collision was marked and the map within reach of the next steps is unchanged (any
    # change there replans at once). 1 replans every step, as SemExp does; the field is
    # the cost of a step, and far-away map changes only matter once the agent gets there.
    replan_every_steps: int = 4

    def __post_init__(self) -> None:
        if self.cell_size_m <= 0 or self.agent_radius_m < 0:
            raise ValueError("need cell_size_m > 0 and agent_radius_m >= 0")
        if not 0 <= self.fallback_dilation_cells <= self.obstacle_dilation_cells:
            raise ValueError("need 0 <= fallback_dilation_cells <= obstacle_dilation_cells")
        if self.agent_clear_cells < 0 or self.lookahead_cells < 1:
            raise ValueError("need agent_clear_cells >= 0 and lookahead_cells >= 1")
        if not 0 < self.turn_threshold_deg < 180:
            raise ValueError(f"turn_threshold_deg must be in (0, 180), got {self.turn_threshold_deg}")
        if self.stop_radius_m < 0 or self.min_progress_m <= 0:
            raise ValueError("need stop_radius_m >= 0 and min_progress_m > 0")
        if self.collision_length_cells < 1 or self.collision_max_width_cells < 1:
            raise ValueError("collision marks need length and width >= 1")
        if self.max_no_progress_steps < 1 or self.max_goal_steps < 1 or self.crop_margin_cells < 1:
            raise ValueError("need max_no_progress_steps, max_goal_steps, crop_margin_cells >= 1")
        if self.replan_every_steps < 1:
            raise ValueError(f"replan_every_steps must be >= 1, got {self.replan_every_steps}")

    @property
    def collision_offset_cells(self) -> int:
        """How far ahead of the agent's centre the marks start: just past its body (4)."""
        return int(math.ceil(self.agent_radius_m / self.cell_size_m))


@dataclass(frozen=True)
class PlanResult:
    action: int
    reachable: bool  # the goal can be reached from the agent on the current map
    distance_m: float  # geodesic distance agent -> goal cells (inf when unreachable)
    short_term_goal_rc: tuple[int, int] | None  # the cell the agent heads for
    failed: bool  # no progress for max_no_progress_steps (or max_goal_steps): pick another goal
    no_progress_steps: int


def _sight_lines(radius: int) -> tuple[np.ndarray, np.ndarray]:
    """Offsets (K, 2) of the cells within `radius` (centre excluded) and, per offset, the
    (K, S, 2) cells sampled along the straight segment to it (for the line-of-sight test)."""
    k = disk_kernel(radius).astype(bool)
    k[radius, radius] = False
    offs = np.argwhere(k) - radius
    t = np.arange(1, 2 * radius + 1) / (2 * radius)
    return offs, np.rint(offs[:, None, :] * t[None, :, None]).astype(int)


class FMMPlanner:
    """Stateful per episode: the collision map, the trail and the progress counter persist
    between calls; `reset(shape)` starts an episode, `reset_goal()` a new goal."""

    def __init__(self, config: PlannerConfig | None = None, shape: tuple[int, int] | None = None) -> None:
        self.config = config or PlannerConfig()
        self._offs, self._rays = _sight_lines(self.config.lookahead_cells)
        self.reset(shape or (1, 1))

    def reset(self, shape: tuple[int, int]) -> None:
        self.shape = (int(shape[0]), int(shape[1]))
        self.collision_map = np.zeros(self.shape, dtype=bool)
        self._trail = np.zeros(self.shape, dtype=np.uint8)  # uint8 for cv2.line
        self._last_cell: tuple[int, int] | None = None
        self._last_collision: tuple[int, int] | None = None
        self._collision_width = 1
        self._collisions = 0
        self.reset_goal()

    def reset_goal(self) -> None:
        """Forget the progress towards the previous goal. plan() also does this by itself
        when the goal mask no longer overlaps the previous one (a growing object goal keeps
        its counter)."""
        self._goal: np.ndarray | None = None
        self._cached: dict | None = None  # the last field and what it was computed from
        self._best_m = math.inf
        self.no_progress_steps = 0
        self.goal_steps = 0

    @property
    def goal_failed(self) -> bool:
        c = self.config
        return self.no_progress_steps >= c.max_no_progress_steps or self.goal_steps >= c.max_goal_steps

    def record_collision(self, agent_rc, heading_deg: float) -> None:
        """Call after a MOVE_FORWARD that did not move the agent: marks the cells just
        ahead of its body, wider on repeated bumps at the same spot (SemExp)."""
        c = self.config
        cell = self._cell(agent_rc)
        same = self._last_collision is not None and max(abs(a - b) for a, b in zip(cell, self._last_collision)) <= 1
        self._collision_width = min(self._collision_width + 2, c.collision_max_width_cells) if same else 1
        self._last_collision = cell
        self._collisions += 1
        h = math.radians(heading_deg)
        fwd, side = np.array([math.sin(h), math.cos(h)]), np.array([math.cos(h), -math.sin(h)])
        w = self._collision_width
        for i in range(c.collision_length_cells):
            for j in range(w):
                p = np.asarray(agent_rc, float) + (c.collision_offset_cells + i) * fwd + (j - w // 2) * side
                r, q = int(math.floor(p[0])), int(math.floor(p[1]))
                if 0 <= r < self.shape[0] and 0 <= q < self.shape[1]:
                    self.collision_map[r, q] = True

    def distance_from_agent(self, obstacle: np.ndarray, explored: np.ndarray, agent_rc, relaxed: bool = False) -> np.ndarray:
        """float32 (H, W): geodesic distance (m) from the agent to every cell it can reach
        on the planning domain (inf elsewhere). `relaxed` uses the fallback dilation."""
        self._check(obstacle, explored)
        cell = self._cell(agent_rc)
        self._visit(cell)
        box = self._box([explored], cell)
        dil = self.config.fallback_dilation_cells if relaxed else self.config.obstacle_dilation_cells
        dom, _ = self._domain(obstacle, explored, box, cell, dil)
        src = np.zeros_like(dom)
        src[cell[0] - box[0], cell[1] - box[2]] = True
        out = np.full(self.shape, np.inf, dtype=np.float32)
        out[box[0] : box[1], box[2] : box[3]] = fmm_distance(src, dom, self.config.cell_size_m)
        return out

    def plan(self, obstacle: np.ndarray, explored: np.ndarray, goal_mask: np.ndarray, agent_rc, heading_deg: float) -> PlanResult:
        """The next action towards the nearest goal cell (any cell of `goal_mask`)."""
        c = self.config
        self._check(obstacle, explored)
        goal_mask = np.asarray(goal_mask, dtype=bool)
        if goal_mask.shape != self.shape:
            raise ValueError(f"goal_mask {goal_mask.shape} does not match the map {self.shape}")
        # A new goal shares no cell with the last one (an empty goal stays the same goal,
        # so that its counter can fire too).
        if self._goal is None or not ((goal_mask & self._goal).any() or np.array_equal(goal_mask, self._goal)):
            self.reset_goal()
        self._goal = goal_mask.copy()
        cell = self._cell(agent_rc)
        self._visit(cell)
        cached = self._reusable(obstacle, goal_mask, cell)
        if cached is not None:
            box, field, dom = cached["box"], cached["field"], cached["dom"]
            a = (cell[0] - box[0], cell[1] - box[2])
        else:
            box = self._box([explored, goal_mask], cell)
            a = (cell[0] - box[0], cell[1] - box[2])
            field, dom = self._field(obstacle, explored, goal_mask, box, cell, a)
            self._cached = {
                "box": box, "field": field, "dom": dom, "age": 0, "collisions": self._collisions,
                "near": self._near(obstacle, cell).copy(), "near_at": cell, "goal": self._goal,
            }
        self._cached["age"] += 1
        d = float(field[a])
        self._count_progress(d)
        if not math.isfinite(d):
            # Turning in place is harmless and lets the mapper see more; the caller reads
            # reachable=False (and, after a while, failed) and picks another goal.
            return PlanResult(TURN_LEFT, False, math.inf, None, self.goal_failed, self.no_progress_steps)
        if d <= c.stop_radius_m:
            return PlanResult(STOP, True, d, cell, False, self.no_progress_steps)
        stg = self._short_term_goal(field, dom, a)
        if stg is None:  # only at a local minimum, which a finite FMM field does not have
            return PlanResult(TURN_LEFT, True, d, None, self.goal_failed, self.no_progress_steps)
        stg_rc = (stg[0] + box[0], stg[1] + box[2])
        action = self._steer(agent_rc, heading_deg, stg_rc)
        return PlanResult(action, True, d, stg_rc, self.goal_failed, self.no_progress_steps)

    def _field(self, obstacle, explored, goal_mask, box, cell, a) -> tuple[np.ndarray, np.ndarray]:
        """The FMM field from the goal over the planning domain inside `box`, under the full
        dilation, or the fallback one where the full one cuts the agent off."""
        c = self.config
        goal = goal_mask[box[0] : box[1], box[2] : box[3]]
        field = dom = None
        for dil in dict.fromkeys((c.obstacle_dilation_cells, c.fallback_dilation_cells)):
            dom, free = self._domain(obstacle, explored, box, cell, dil)
            # The front must be able to leave the goal: goal cells inside obstacles (an
            # object) or in the dilated band (a frontier by a wall) reach out through the
            # raw free cells near them, as the ground truth does (datagen/geodesic.py).
            near = cv2.dilate(goal.astype(np.uint8), disk_kernel(dil + 1.0)).astype(bool)
            dom = dom | goal | (near & free)
            field = fmm_distance(goal, dom, c.cell_size_m)
            if np.isfinite(field[a]):
                break
        return field, dom

    def _near(self, obstacle: np.ndarray, cell: tuple[int, int]) -> np.ndarray:
        """The obstacle cells within one forward step (plus the dilation) of a cell: a new
        obstacle there may block the next step; one farther away is in this window before
        the agent can reach it, or is met by the next scheduled replan."""
        c = self.config
        k = c.lookahead_cells + int(math.ceil(c.obstacle_dilation_cells)) + 1
        return obstacle[max(cell[0] - k, 0) : cell[0] + k + 1, max(cell[1] - k, 0) : cell[1] + k + 1]

    def _reusable(self, obstacle: np.ndarray, goal_mask: np.ndarray, cell: tuple[int, int]) -> dict | None:
        """The cached field, if it is still valid for this step (see replan_every_steps)."""
        ch = self._cached
        if ch is None or ch["age"] >= self.config.replan_every_steps or ch["collisions"] != self._collisions:
            return None
        r0, r1, c0, c1 = ch["box"]
        if not (r0 <= cell[0] < r1 and c0 <= cell[1] < c1):
            return None
        # the window around the cell the field was computed at covers the next steps
        if not np.array_equal(self._near(obstacle, ch["near_at"]), ch["near"]):
            return None
        if not np.array_equal(goal_mask, ch["goal"]):
            return None
        if not math.isfinite(float(ch["field"][cell[0] - r0, cell[1] - c0])):
            return None
        return ch

    def _check(self, obstacle: np.ndarray, explored: np.ndarray) -> None:
        if np.shape(obstacle) != self.shape or np.shape(explored) != self.shape:
            raise ValueError(f"maps {np.shape(obstacle)}, {np.shape(explored)} do not match reset shape {self.shape}")

    def _cell(self, agent_rc) -> tuple[int, int]:
        r = min(max(int(math.floor(agent_rc[0])), 0), self.shape[0] - 1)
        q = min(max(int(math.floor(agent_rc[1])), 0), self.shape[1] - 1)
        return r, q

    def _visit(self, cell: tuple[int, int]) -> None:
        """Extend the trail by the segment just walked; a jump longer than two forward
        steps is a reset or a relocalisation, not a walk, and draws nothing."""
        last = self._last_cell
        if last is not None and max(abs(cell[0] - last[0]), abs(cell[1] - last[1])) <= 2 * self.config.lookahead_cells:
            # 4-connected, because the FMM stencil never crosses a corner-only link
            cv2.line(self._trail, (last[1], last[0]), (cell[1], cell[0]), 1, lineType=4)
        self._trail[cell] = 1
        self._last_cell = cell

    def _box(self, masks: list[np.ndarray], cell: tuple[int, int]) -> tuple[int, int, int, int]:
        """(r0, r1, c0, c1): the crop holding the agent, the masks' cells, the collision
        marks and the trail, plus the margin."""
        r0 = r1 = cell[0]
        c0 = c1 = cell[1]
        for m in [*masks, self.collision_map, self._trail]:
            rows, cols = np.flatnonzero(m.any(1)), np.flatnonzero(m.any(0))
            if rows.size:
                r0, r1 = min(r0, rows[0]), max(r1, rows[-1])
                c0, c1 = min(c0, cols[0]), max(c1, cols[-1])
        g = self.config.crop_margin_cells
        return max(r0 - g, 0), min(r1 + g + 1, self.shape[0]), max(c0 - g, 0), min(c1 + g + 1, self.shape[1])

    def _domain(self, obstacle, explored, box, cell, dilation_cells: float) -> tuple[np.ndarray, np.ndarray]:
        """(traversable, raw free) inside `box`: where the agent's centre may go, and the
        cells that are neither obstacle nor collision mark."""
        r0, r1, c0, c1 = box
        # Dilate on a crop padded by the kernel radius, so obstacles just outside the box
        # still push into it.
        pad = int(math.ceil(dilation_cells)) + 1
        R0, R1, C0, C1 = max(r0 - pad, 0), min(r1 + pad, self.shape[0]), max(c0 - pad, 0), min(c1 + pad, self.shape[1])
        blocked = np.asarray(obstacle[R0:R1, C0:C1], bool) | self.collision_map[R0:R1, C0:C1]
        if not self.config.unexplored_is_free:
            blocked = blocked | ~np.asarray(explored[R0:R1, C0:C1], bool)
        grown = blocked
        if dilation_cells > 0:
            grown = cv2.dilate(blocked.astype(np.uint8), disk_kernel(dilation_cells)).astype(bool)
        inner = (slice(r0 - R0, r1 - R0), slice(c0 - C0, c1 - C0))
        free = ~blocked[inner]
        dom = ~grown[inner] | self._trail[r0:r1, c0:c1].astype(bool)
        k = self.config.agent_clear_cells
        ar, ac = cell[0] - r0, cell[1] - c0
        dom[max(ar - k, 0) : ar + k + 1, max(ac - k, 0) : ac + k + 1] = True
        return dom | corner_bridges(dom, free), free

    def _short_term_goal(self, field: np.ndarray, dom: np.ndarray, a: tuple[int, int]) -> tuple[int, int] | None:
        """The lowest cell of the field within the lookahead, preferring cells in straight
        sight (every cell along the segment in the domain), strictly below the agent's."""
        h, w = field.shape
        cand = self._offs + np.array(a)
        pts = self._rays + np.array(a)
        inside = (cand[:, 0] >= 0) & (cand[:, 0] < h) & (cand[:, 1] >= 0) & (cand[:, 1] < w)
        pin = (pts[..., 0] >= 0) & (pts[..., 0] < h) & (pts[..., 1] >= 0) & (pts[..., 1] < w)
        seen = np.where(pin, dom[np.clip(pts[..., 0], 0, h - 1), np.clip(pts[..., 1], 0, w - 1)], False).all(1)
        vals = np.where(inside, field[np.clip(cand[:, 0], 0, h - 1), np.clip(cand[:, 1], 0, w - 1)], np.inf)
        downhill = vals < field[a]
        for ok in (downhill & seen, downhill):
            if ok.any():
                i = int(np.argmin(np.where(ok, vals, np.inf)))
                return int(cand[i, 0]), int(cand[i, 1])
        return None

    def _steer(self, agent_rc, heading_deg: float, stg_rc: tuple[int, int]) -> int:
        want = math.degrees(math.atan2(stg_rc[0] + 0.5 - agent_rc[0], stg_rc[1] + 0.5 - agent_rc[1]))
        rel = (want - heading_deg + 180.0) % 360.0 - 180.0  # > 0: the goal is to the left
        if rel > self.config.turn_threshold_deg:
            return TURN_LEFT
        if rel < -self.config.turn_threshold_deg:
            return TURN_RIGHT
        return MOVE_FORWARD

    def _count_progress(self, d: float) -> None:
        """Progress = a new best distance by at least min_progress_m. When the map changes
        under the agent (a wall seen, a collision marked) the distance jumps up; the best is
        then re-based to the new value so that walking the detour counts as progress, but
        the counter is not reset by the jump itself."""
        c = self.config
        self.goal_steps += 1
        if math.isfinite(d) and d < self._best_m - c.min_progress_m:
            self._best_m = d
            self.no_progress_steps = 0
            return
        if math.isfinite(d) and d > self._best_m + c.min_progress_m:
            self._best_m = d
        self.no_progress_steps += 1

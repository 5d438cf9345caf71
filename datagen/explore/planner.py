"""Fast Marching planner: goal cells + the agent's map -> the next discrete action.

SemExp's deterministic local policy, rewritten (facts from Chaplot et al.'s
`envs/utils/fmm_planner.py` and `agents/sem_exp.py`):
- obstacles, and the cells where a forward step was blocked (the collision map), are
  dilated by the agent's size; unexplored cells count as free (optimistic planning);
- a small square around the agent is always free, and so is the agent's own trail outside
  the collision marks, so a noisy map can never wall the agent in where it physically
  stands or has walked, and a bump still closes the way it was taken;
- a geodesic field is grown from the goal cells by scikit-fmm; the short-term goal is the
  cell, within `lookahead_cells` of the agent (one forward step) and in straight sight
  through free cells, where the field is lowest;
- turn toward the short-term goal until it lies within half a turn of the heading, then
  step forward; STOP once the geodesic distance to the goal is within the stop radius.

Additions for callers that must never hang: an unreachable goal gives reachable=False and
a turn (never STOP), and a counter of steps without progress flags the goal as failed.

Speed (the FMM is most of a step's cost in data generation): the field is reused for a
few steps (PlannerConfig.replan_every_steps); reachability is decided by the fine
domain's connected pieces, so an unreachable goal costs no FMM; a nearby goal gets the
exact field from a small crop around it; a large crop far from the goal gets a field on
a 2x coarser grid (PlannerConfig.coarse_above_cells), and so does distance_from_agent
beyond the agent's surroundings. Near the goal (and near the agent, for
distance_from_agent) the field is always the exact fine one.

Modules: this one holds the config, the plan step (the field's reuse, the short-term goal,
the steering); datagen/explore/planner_fields.py computes the FMM fields (exact, banded,
coarse); datagen/explore/planner_state.py keeps the collision marks, the trail (the marks win
over it) and the progress counter, and builds the planning domain from them.

Map convention (datagen/world/topdown.py): cell (row, col), rows grow with +y, cols with +x;
the agent's position is continuous in cells (centres at +0.5), its heading in degrees
counter-clockwise from +x (+col): heading 90 moves toward increasing row.
"""

from __future__ import annotations

import math
from dataclasses import dataclass

import cv2
import numpy as np

from datagen.explore.planner_fields import FINE_NEAR_GOAL_M, GoalFields
from datagen.explore.planner_state import Progress, WalkMarks, mask_bbox
from datagen.spec import MOVE_FORWARD, SPEC, STOP, TURN_LEFT, TURN_RIGHT
from datagen.world.topdown import disk_kernel


@dataclass(frozen=True)
class PlannerConfig:
    cell_size_m: float = SPEC.map.cell_size_m
    agent_radius_m: float = SPEC.agent.radius_m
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
    max_goal_steps: int = SPEC.agent.max_steps  # hard cap per goal (an episode's length)
    unexplored_is_free: bool = True
    # Planning is cropped to the explored area, goal, agent and marks plus this margin:
    # beyond it lies only unknown (free) space, and early in an episode the crop is a
    # fraction of the 480 x 480 global map (an FMM costs in proportion to its cells).
    crop_margin_cells: int = 40
    # Reuse the last FMM field for up to this many steps while the goal is the same, no
    # collision was marked and the map within reach of the next steps is unchanged (any
    # change there replans at once: the window of _near around the cell the field was
    # computed at, and around where the agent is now). 1 replans every step, as SemExp
    # does; the field is the cost of a step, and far-away map changes only matter once the
    # agent gets there.
    replan_every_steps: int = 4
    # Crops of more than this many cells get their FMM field on a 2x coarser grid (10 cm
    # cells: a goal when any of its 4 fine cells is, free when 2 of them are, see
    # planner_fields._pool_free), ~4x cheaper, upsampled (bilinear over the finite coarse
    # cells) to the fine grid for the short-term goal, which is still picked among fine domain cells in
    # straight sight. The fine field is still used where it matters or comes cheap: within
    # stop_radius_m + 1 m of the goal (the STOP rule reads the exact distance), when the
    # coarse grid cuts the agent off (a passage only the fine grid keeps open), and when a
    # bound on the distance (a nearby goal) lets a small crop around the goal give the
    # exact field. Reachability is always decided on the fine grid. The coarse distance is
    # within a few percent of the fine one (its paths keep a little more clearance).
    # 0 = always the fine field. The default, 120 x 120 cells, keeps the small maps of
    # tests/test_planner.py on the fine grid; a data generation crop (~300 x 300 cells)
    # goes coarse.
    coarse_above_cells: int = 120 * 120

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
        if self.coarse_above_cells < 0:
            raise ValueError(f"coarse_above_cells must be >= 0, got {self.coarse_above_cells}")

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



def _flat_cells(m: np.ndarray) -> np.ndarray:
    """np.flatnonzero of a bool mask, fast for the common single-cell goal."""
    if m.flags.c_contiguous and cv2.countNonZero(m.view(np.uint8)) == 1:
        return np.array([int(m.argmax())])
    return np.flatnonzero(m)


class FMMPlanner:
    """Stateful per episode: the collision map, the trail and the progress counter persist
    between calls; `reset(shape)` starts an episode, `reset_goal()` a new goal."""

    def __init__(self, config: PlannerConfig | None = None, shape: tuple[int, int] | None = None) -> None:
        self.config = config or PlannerConfig()
        self._offs, self._rays = _sight_lines(self.config.lookahead_cells)
        self._flat_w: int | None = None  # the crop width _flat holds flat offsets for
        self.marks = WalkMarks(self.config, shape or (1, 1))
        self.fields = GoalFields(self.config, self.marks)
        self.progress = Progress(self.config)
        self.reset(shape or (1, 1))

    def reset(self, shape: tuple[int, int]) -> None:
        self.marks.reset(shape)
        self.shape = self.marks.shape
        # the last distance_from_agent field: a bound on the distance to a goal picked on it
        self._reach: dict | None = None
        self.reset_goal()

    def reset_goal(self) -> None:
        """Forget the progress towards the previous goal. plan() also does this by itself
        when the goal mask no longer overlaps the previous one (a growing object goal keeps
        its counter)."""
        self._goal: np.ndarray | None = None  # flat indices of the goal cells
        self._cached: dict | None = None  # the last field and what it was computed from
        self.progress.reset()

    @property
    def collision_map(self) -> np.ndarray:
        """bool (H, W): the cells marked by collisions (see record_collision)."""
        return self.marks.collision_map

    @property
    def no_progress_steps(self) -> int:
        return self.progress.no_progress_steps

    @property
    def goal_steps(self) -> int:
        return self.progress.goal_steps

    @property
    def goal_failed(self) -> bool:
        return self.progress.failed

    def record_collision(self, agent_rc, heading_deg: float) -> None:
        """Call after a MOVE_FORWARD that did not move the agent: marks the cells just
        ahead of its body, wider on repeated bumps at the same spot (SemExp). The marks
        win over the agent's trail (datagen/explore/planner_state.py)."""
        self.marks.record_collision(agent_rc, heading_deg)

    def distance_from_agent(self, obstacle: np.ndarray, explored: np.ndarray, agent_rc, relaxed: bool = False,
                            explored_box=None) -> np.ndarray:
        """float32 (H, W): geodesic distance (m) from the agent to every cell it can reach
        on the planning domain (inf elsewhere). `relaxed` uses the fallback dilation.
        `explored_box`: mask_bbox(explored) when the caller keeps it (the mapper does),
        saving a pass over the map."""
        self._check(obstacle, explored)
        cell = self.marks.cell(agent_rc)
        self.marks.visit(cell)
        box = self.marks.crop_box([mask_bbox(explored) if explored_box is None else explored_box], cell)
        dil = self.config.fallback_dilation_cells if relaxed else self.config.obstacle_dilation_cells
        dom, _ = self.marks.domain(obstacle, explored, box, cell, dil)
        field = self.fields.from_agent(dom, (cell[0] - box[0], cell[1] - box[2]), box)
        out = np.full(self.shape, np.inf, dtype=np.float32)
        out[box[0] : box[1], box[2] : box[3]] = field
        # A goal picked on this field is planned next from this very cell: its distance here
        # bounds the field that plan() needs (see GoalFields.band).
        self._reach = {"cell": cell, "dil": dil, "collisions": self.marks.collisions, "out": out}
        return out

    def plan(self, obstacle: np.ndarray, explored: np.ndarray, goal_mask: np.ndarray, agent_rc, heading_deg: float,
             exact: bool = False, explored_box=None) -> PlanResult:
        """The next action towards the nearest goal cell (any cell of `goal_mask`). `exact`:
        never the coarse field (see PlannerConfig.coarse_above_cells), for goals whose
        approach must be planned on the fine domain all the way (an object: its region's
        edge can leave slivers of the dilated band that the coarse grid steps over).
        `explored_box`: as in distance_from_agent."""
        c = self.config
        self._check(obstacle, explored)
        goal_mask = np.asarray(goal_mask, dtype=bool)
        if goal_mask.shape != self.shape:
            raise ValueError(f"goal_mask {goal_mask.shape} does not match the map {self.shape}")
        # The goal's cells as flat indices: a cheap key to compare goals by. A new goal
        # shares no cell with the last one (an empty goal stays the same goal, so that its
        # counter can fire too).
        goal = _flat_cells(goal_mask)
        if self._goal is None or not (np.array_equal(goal, self._goal) or np.isin(goal, self._goal, assume_unique=True).any()):
            self.reset_goal()
        self._goal = goal
        cell = self.marks.cell(agent_rc)
        self.marks.visit(cell)
        cached = self._reusable(obstacle, goal, cell, exact)
        if cached is None:
            goal_box = None  # inclusive, from the (row-major sorted) flat indices
            if goal.size:
                cols = goal % self.shape[1]
                goal_box = (int(goal[0]) // self.shape[1], int(goal[-1]) // self.shape[1], int(cols.min()), int(cols.max()))
            box = self.marks.crop_box([mask_bbox(explored) if explored_box is None else explored_box, goal_box], cell)
            hint = self._hint(goal_mask, goal_box, cell)
            cached = self.fields.field(obstacle, explored, goal_mask, goal_box, box, cell, hint, coarse=not exact)
            cached.update({
                "age": 0, "collisions": self.marks.collisions, "near": self._near(obstacle, cell).copy(),
                "near_at": cell, "goal": goal,
                "obstacle": obstacle[cached["box"][0] : cached["box"][1], cached["box"][2] : cached["box"][3]].copy(),
            })
            self._cached = cached
        box, field, dom = cached["box"], cached["field"], cached["dom"]
        a = (cell[0] - box[0], cell[1] - box[2])
        cached["age"] += 1
        d = float(field[a])
        self.progress.count(d)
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

    def _hint(self, goal_mask, goal_box, cell) -> float | None:
        """A guess at the distance (m) from the agent to the goal, for GoalFields.band: the last
        field's value here (a replan of the same goal), or the distance_from_agent field's
        minimum over the goal cells when it was computed from this cell."""
        if goal_box is None:
            return None
        ch = self._cached
        if ch is not None and np.array_equal(ch["goal"], self._goal):
            r0, r1, c0, c1 = ch["box"]
            if r0 <= cell[0] < r1 and c0 <= cell[1] < c1:
                d = float(ch["field"][cell[0] - r0, cell[1] - c0])
                if math.isfinite(d):
                    return d
        re = self._reach
        if re is not None and re["cell"] == cell and re["collisions"] == self.marks.collisions:
            g0, g1, h0, h1 = goal_box
            win = re["out"][g0 : g1 + 1, h0 : h1 + 1][goal_mask[g0 : g1 + 1, h0 : h1 + 1]]
            d = float(win.min())
            # under the fallback dilation it is no bound for the full one
            if math.isfinite(d) and re["dil"] == self.config.obstacle_dilation_cells:
                return d
        return None

    def _near(self, obstacle: np.ndarray, cell: tuple[int, int]) -> np.ndarray:
        """The obstacle cells within one forward step (plus the dilation) of a cell: a new
        obstacle there may block the next step; one farther away is in this window before
        the agent can reach it, or is met by the next scheduled replan."""
        c = self.config
        k = c.lookahead_cells + int(math.ceil(c.obstacle_dilation_cells)) + 1
        return obstacle[max(cell[0] - k, 0) : cell[0] + k + 1, max(cell[1] - k, 0) : cell[1] + k + 1]

    def _reusable(self, obstacle: np.ndarray, goal: np.ndarray, cell: tuple[int, int], exact: bool = False) -> dict | None:
        """The cached field, if it is still valid for this step (see replan_every_steps);
        never a coarse one for an `exact` plan."""
        ch = self._cached
        if ch is None or ch["age"] >= self.config.replan_every_steps or ch["collisions"] != self.marks.collisions:
            return None
        r0, r1, c0, c1 = ch["box"]
        if not (r0 <= cell[0] < r1 and c0 <= cell[1] < c1):
            return None
        # the window around the cell the field was computed at covers the next steps, and
        # the same window around where the agent is now (inside the crop: the map beyond
        # is no part of the field) catches what it has seen since it walked away
        if not np.array_equal(self._near(obstacle, ch["near_at"]), ch["near"]):
            return None
        k = self.config.lookahead_cells + int(math.ceil(self.config.obstacle_dilation_cells)) + 1
        w0, w1 = max(cell[0] - k, r0), min(cell[0] + k + 1, r1)
        v0, v1 = max(cell[1] - k, c0), min(cell[1] + k + 1, c1)
        if not np.array_equal(obstacle[w0:w1, v0:v1], ch["obstacle"][w0 - r0 : w1 - r0, v0 - c0 : v1 - c0]):
            return None
        if not np.array_equal(goal, ch["goal"]):
            return None
        d = float(ch["field"][cell[0] - r0, cell[1] - c0])
        if not math.isfinite(d):
            return None
        if ch["coarse"] and (exact or d <= self.config.stop_radius_m + FINE_NEAR_GOAL_M):
            return None  # an exact plan, or near the goal: replan on the fine grid
        return ch

    def _check(self, obstacle: np.ndarray, explored: np.ndarray) -> None:
        if np.shape(obstacle) != self.shape or np.shape(explored) != self.shape:
            raise ValueError(f"maps {np.shape(obstacle)}, {np.shape(explored)} do not match reset shape {self.shape}")

    def _short_term_goal(self, field: np.ndarray, dom: np.ndarray, a: tuple[int, int]) -> tuple[int, int] | None:
        """The lowest cell of the field within the lookahead, preferring cells in straight
        sight (every cell along the segment in the domain), strictly below the agent's."""
        h, w = field.shape
        r = self.config.lookahead_cells
        if r <= a[0] < h - r and r <= a[1] < w - r and field.flags.c_contiguous and dom.flags.c_contiguous:
            # every sampled cell is inside the crop: flat offsets, no clipping
            offs, rays = self._flat_offsets(w)
            i0 = a[0] * w + a[1]
            vals = field.ravel()[offs + i0]
            seen = dom.ravel()[rays + i0].all(1)
        else:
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
                return a[0] + int(self._offs[i, 0]), a[1] + int(self._offs[i, 1])
        return None

    def _flat_offsets(self, width: int) -> tuple[np.ndarray, np.ndarray]:
        """_sight_lines' offsets as flat offsets in a C-ordered crop of this width."""
        if self._flat_w != width:
            self._flat = (self._offs[:, 0] * width + self._offs[:, 1], self._rays[..., 0] * width + self._rays[..., 1])
            self._flat_w = width
        return self._flat

    def _steer(self, agent_rc, heading_deg: float, stg_rc: tuple[int, int]) -> int:
        want = math.degrees(math.atan2(stg_rc[0] + 0.5 - agent_rc[0], stg_rc[1] + 0.5 - agent_rc[1]))
        rel = (want - heading_deg + 180.0) % 360.0 - 180.0  # > 0: the goal is to the left
        if rel > self.config.turn_threshold_deg:
            return TURN_LEFT
        if rel < -self.config.turn_threshold_deg:
            return TURN_RIGHT
        return MOVE_FORWARD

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

Speed (the FMM is most of a step's cost in data generation): the field is reused for a
few steps (PlannerConfig.replan_every_steps); reachability is decided by the fine
domain's connected pieces, so an unreachable goal costs no FMM; a nearby goal gets the
exact field from a small crop around it (_band); a large crop far from the goal gets a
field on a 2x coarser grid (PlannerConfig.coarse_above_cells), and so does
distance_from_agent beyond the agent's surroundings. Near the goal (and near the agent,
for distance_from_agent) the field is always the exact fine one.

Map convention (datagen/topdown.py): cell (row, col), rows grow with +y, cols with +x;
the agent's position is continuous in cells (centres at +0.5), its heading in degrees
counter-clockwise from +x (+col): heading 90 moves toward increasing row.
"""

from __future__ import annotations

import math
from dataclasses import dataclass
from functools import lru_cache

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
    # change there replans at once: the window of _near around the cell the field was
    # computed at, and around where the agent is now). 1 replans every step, as SemExp
    # does; the field is the cost of a step, and far-away map changes only matter once the
    # agent gets there.
    replan_every_steps: int = 4
    # Crops of more than this many cells get their FMM field on a 2x coarser grid (10 cm
    # cells: a goal when any of its 4 fine cells is, free when 2 of them are, see
    # _pool_free), ~4x cheaper, upsampled (bilinear over the finite coarse cells) to the
    # fine grid for the short-term goal, which is still picked among fine domain cells in
    # straight sight. The fine field is still used where it matters or comes cheap: within
    # stop_radius_m + 1 m of the goal (the STOP rule reads the exact distance), when the
    # coarse grid cuts the agent off (a passage only the fine grid keeps open), and when a
    # bound on the distance (a nearby goal) lets a small crop around the goal give the
    # exact field. Reachability is always decided on the fine grid. The coarse distance is
    # within a few percent of the fine one (its paths keep a little more clearance).
    # 0 = always the fine field. The default, 120 x 120 cells, keeps the small maps of
    # tests/test_planner.py on the fine grid; a data generation crop (~300 x 300, one fine
    # FMM ~15 ms, one coarse ~3-4 ms) goes coarse.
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


# How close to the goal (beyond the stop radius) a coarse field is never used: the STOP
# rule and the last steps read the exact fine distance there.
_FINE_NEAR_GOAL_M = 1.0


# How deep _coarse fills the fine cells that no coarse cell covers: the fringe along the
# walls is 1-2 cells wide; distance_from_agent, which must reach every cell, fills deeper.
_FILL_STEPS = 6
_CROSS = cv2.getStructuringElement(cv2.MORPH_CROSS, (3, 3))


@lru_cache(maxsize=16)
def _kernel(radius_cells: float) -> np.ndarray:
    return disk_kernel(radius_cells)


def _flat_cells(m: np.ndarray) -> np.ndarray:
    """np.flatnonzero of a bool mask, fast for the common single-cell goal."""
    if m.flags.c_contiguous and cv2.countNonZero(m.view(np.uint8)) == 1:
        return np.array([int(m.argmax())])
    return np.flatnonzero(m)


def _mask_bbox(m: np.ndarray) -> tuple[int, int, int, int] | None:
    """(r0, r1, c0, c1), inclusive, of a bool mask's cells (None when empty), by cv2."""
    u = np.ascontiguousarray(m, dtype=bool).view(np.uint8)
    x, y, w, h = cv2.boundingRect(u)
    return None if w == 0 else (y, y + h - 1, x, x + w - 1)


def _area(box) -> int:
    return (box[1] - box[0]) * (box[3] - box[2])


def _union(a, b):
    if a is None:
        return b
    if b is None:
        return a
    return min(a[0], b[0]), max(a[1], b[1]), min(a[2], b[2]), max(a[3], b[3])


def _pool_free(dp: np.ndarray) -> np.ndarray:
    """The coarse domain of a fine one (even shape): a coarse cell is in it when at least
    2 of its 4 fine cells are. Requiring all 4 shifts every wall by up to a fine cell and
    narrows every passage by two (on data generation maps: +0.5 m on the agent's
    distance, a different short-term goal every third step); requiring 1 opens the coarse
    front through non-domain strips up to 2 fine cells thick (a shortcut of 9 m seen).
    With 2 of 4 neither happened (under -2.5 cm, 90 % the same short-term goal), because
    the dilated obstacles are at least 2 x fallback_dilation_cells + 1 thick."""
    u = dp.view(np.uint8)
    return (u[0::2, 0::2] + u[0::2, 1::2] + u[1::2, 0::2] + u[1::2, 1::2]) >= 2


def _pool_any(p: np.ndarray) -> np.ndarray:
    return p[0::2, 0::2] | p[0::2, 1::2] | p[1::2, 0::2] | p[1::2, 1::2]


def _upsample2(coarse: np.ndarray, shape: tuple[int, int]) -> np.ndarray:
    """Bilinear 2x upsampling of a field with +inf holes: each fine cell averages the
    finite coarse cells of its bilinear stencil (renormalised weights), inf if none is."""
    fin = np.isfinite(coarse)
    v = np.where(fin, coarse, 0.0).astype(np.float32)
    size = (2 * coarse.shape[1], 2 * coarse.shape[0])
    num = cv2.resize(v, size, interpolation=cv2.INTER_LINEAR)
    den = cv2.resize(fin.astype(np.float32), size, interpolation=cv2.INTER_LINEAR)
    out = np.full(den.shape, np.inf, dtype=np.float32)
    np.divide(num, den, out=out, where=den > 1e-3)
    return np.ascontiguousarray(out[: shape[0], : shape[1]])


class FMMPlanner:
    """Stateful per episode: the collision map, the trail and the progress counter persist
    between calls; `reset(shape)` starts an episode, `reset_goal()` a new goal."""

    def __init__(self, config: PlannerConfig | None = None, shape: tuple[int, int] | None = None) -> None:
        self.config = config or PlannerConfig()
        self._offs, self._rays = _sight_lines(self.config.lookahead_cells)
        self._flat_w: int | None = None  # the crop width _flat holds flat offsets for
        self.reset(shape or (1, 1))

    def reset(self, shape: tuple[int, int]) -> None:
        self.shape = (int(shape[0]), int(shape[1]))
        self.collision_map = np.zeros(self.shape, dtype=bool)
        self._trail = np.zeros(self.shape, dtype=np.uint8)  # uint8 for cv2.line
        self._marks_box: tuple[int, int, int, int] | None = None  # of the trail and the marks
        self._last_cell: tuple[int, int] | None = None
        self._last_collision: tuple[int, int] | None = None
        self._collision_width = 1
        self._collisions = 0
        # the last distance_from_agent field: a bound on the distance to a goal picked on it
        self._reach: dict | None = None
        self.reset_goal()

    def reset_goal(self) -> None:
        """Forget the progress towards the previous goal. plan() also does this by itself
        when the goal mask no longer overlaps the previous one (a growing object goal keeps
        its counter)."""
        self._goal: np.ndarray | None = None  # flat indices of the goal cells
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
                    self._marks_box = _union(self._marks_box, (r, r, q, q))

    def distance_from_agent(self, obstacle: np.ndarray, explored: np.ndarray, agent_rc, relaxed: bool = False) -> np.ndarray:
        """float32 (H, W): geodesic distance (m) from the agent to every cell it can reach
        on the planning domain (inf elsewhere). `relaxed` uses the fallback dilation."""
        self._check(obstacle, explored)
        cell = self._cell(agent_rc)
        self._visit(cell)
        box = self._box([_mask_bbox(explored)], cell)
        dil = self.config.fallback_dilation_cells if relaxed else self.config.obstacle_dilation_cells
        dom, _ = self._domain(obstacle, explored, box, cell, dil)
        a = (cell[0] - box[0], cell[1] - box[2])
        field = None
        if self.config.coarse_above_cells and dom.size > self.config.coarse_above_cells:
            field = self._coarse_from(dom, a, box)
        if field is None:
            src = np.zeros_like(dom)
            src[a] = True
            field = fmm_distance(src, dom, self.config.cell_size_m)
        else:
            self._refine_near(field, dom, a)
        out = np.full(self.shape, np.inf, dtype=np.float32)
        out[box[0] : box[1], box[2] : box[3]] = field
        # A goal picked on this field is planned next from this very cell: its distance here
        # bounds the field that plan() needs (see _band).
        self._reach = {"cell": cell, "dil": dil, "collisions": self._collisions, "out": out}
        return out

    def plan(self, obstacle: np.ndarray, explored: np.ndarray, goal_mask: np.ndarray, agent_rc, heading_deg: float) -> PlanResult:
        """The next action towards the nearest goal cell (any cell of `goal_mask`)."""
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
        cell = self._cell(agent_rc)
        self._visit(cell)
        cached = self._reusable(obstacle, goal, cell)
        if cached is None:
            goal_box = None  # inclusive, from the (row-major sorted) flat indices
            if goal.size:
                cols = goal % self.shape[1]
                goal_box = (int(goal[0]) // self.shape[1], int(goal[-1]) // self.shape[1], int(cols.min()), int(cols.max()))
            box = self._box([_mask_bbox(explored), goal_box], cell)
            hint = self._hint(goal_mask, goal_box, cell)
            cached = self._field(obstacle, explored, goal_mask, goal_box, box, cell, hint)
            cached.update({
                "age": 0, "collisions": self._collisions, "near": self._near(obstacle, cell).copy(),
                "near_at": cell, "goal": goal,
                "obstacle": obstacle[cached["box"][0] : cached["box"][1], cached["box"][2] : cached["box"][3]].copy(),
            })
            self._cached = cached
        box, field, dom = cached["box"], cached["field"], cached["dom"]
        a = (cell[0] - box[0], cell[1] - box[2])
        cached["age"] += 1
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

    def _hint(self, goal_mask, goal_box, cell) -> float | None:
        """A guess at the distance (m) from the agent to the goal, for _band: the last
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
        if re is not None and re["cell"] == cell and re["collisions"] == self._collisions:
            g0, g1, h0, h1 = goal_box
            win = re["out"][g0 : g1 + 1, h0 : h1 + 1][goal_mask[g0 : g1 + 1, h0 : h1 + 1]]
            d = float(win.min())
            # under the fallback dilation it is no bound for the full one
            if math.isfinite(d) and re["dil"] == self.config.obstacle_dilation_cells:
                return d
        return None

    def _goal_domain(self, obstacle, explored, goal_mask, goal_box, box, cell, dil) -> tuple[np.ndarray, np.ndarray]:
        """(domain, goal) inside `box` under a dilation. The front must be able to leave
        the goal: goal cells inside obstacles (an object) or in the dilated band (a frontier
        by a wall) reach out through the raw free cells near them, as the ground truth does
        (datagen/geodesic.py)."""
        goal = goal_mask[box[0] : box[1], box[2] : box[3]]
        dom, free = self._domain(obstacle, explored, box, cell, dil)
        dom |= goal
        if goal_box is not None:
            # dilate only around the goal's cells (+ the kernel's radius)
            k = int(math.floor(dil + 1.0))
            r0, r1 = max(goal_box[0] - k - box[0], 0), min(goal_box[1] + k + 1 - box[0], dom.shape[0])
            c0, c1 = max(goal_box[2] - k - box[2], 0), min(goal_box[3] + k + 1 - box[2], dom.shape[1])
            if r0 < r1 and c0 < c1:
                near = cv2.dilate(goal[r0:r1, c0:c1].view(np.uint8), _kernel(dil + 1.0), borderType=cv2.BORDER_CONSTANT, borderValue=0).view(bool)
                dom[r0:r1, c0:c1] |= near & free[r0:r1, c0:c1]
        return dom, goal

    def _field(self, obstacle, explored, goal_mask, goal_box, box, cell, hint) -> dict:
        """The FMM field from the goal over the planning domain inside `box` (or a smaller
        crop of it, see _band), under the full dilation, or the fallback one where the full
        one cuts the agent off: {"box", "field", "dom", "coarse"}.

        In order: the exact fine field in a band around the goal when a hint bounds the
        distance and the band is small; the coarse field (in that band when it is smaller
        than `box`, else in `box`), refined to the fine band near the goal; the fine field
        in `box`. Whether the agent is cut off is decided by the 4-connected pieces of the
        fine domain (the FMM stencil's connectivity), so an unreachable goal costs no FMM."""
        c = self.config
        out = None
        big = bool(c.coarse_above_cells) and _area(box) > c.coarse_above_cells
        for dil in dict.fromkeys((c.obstacle_dilation_cells, c.fallback_dilation_cells)):
            if hint is not None:
                bound, bb = self._band_box(goal_box, box, cell, hint)
                if bb is not None and 3 * _area(bb) <= _area(box):
                    band = self._band(obstacle, explored, goal_mask, goal_box, bb, cell, dil, bound)
                    if band is not None:
                        return band
                elif bb is not None and big and 5 * _area(bb) <= 4 * _area(box):
                    band = self._coarse_field(obstacle, explored, goal_mask, goal_box, box, bb, cell, dil, bound)
                    if band is not None:
                        return band
            dom, goal = self._goal_domain(obstacle, explored, goal_mask, goal_box, box, cell, dil)
            a = (cell[0] - box[0], cell[1] - box[2])
            out = {"box": box, "field": None, "dom": dom, "coarse": False}
            if not self._connected(dom, goal, a):
                continue
            if big:
                coarse = self._coarse_field(obstacle, explored, goal_mask, goal_box, box, box, cell, dil, math.inf, dom, goal)
                if coarse is not None:
                    return coarse
            out["field"] = fmm_distance(goal, dom, c.cell_size_m)
            return out
        # unreachable under every dilation: the field is never read past the agent's cell
        out["field"] = np.full(out["dom"].shape, np.inf, dtype=np.float32)
        return out

    def _coarse_field(self, obstacle, explored, goal_mask, goal_box, box, bb, cell, dil, bound, dom=None, goal=None) -> dict | None:
        """The coarse field in the crop `bb` of `box` (inf where above `bound`, a band as in
        _band), or the fine band near the goal, where the STOP rule reads the distance;
        None when the coarse grid (or the crop) cuts the agent off."""
        c = self.config
        a = (cell[0] - bb[0], cell[1] - bb[2])
        if dom is None:
            dom, goal = self._goal_domain(obstacle, explored, goal_mask, goal_box, bb, cell, dil)
            if not self._connected(dom, goal, a):  # connected in the crop: connected in `box`
                return None
        field = self._coarse(dom, goal, a, bb, bound, fill_steps=2)
        if field is None:
            return None
        d = float(field[a])
        if not math.isfinite(d):
            return None
        if d > c.stop_radius_m + _FINE_NEAR_GOAL_M:
            return {"box": bb, "field": field, "dom": dom, "coarse": True}
        bound, fb = self._band_box(goal_box, box, cell, d)
        return None if fb is None else self._band(obstacle, explored, goal_mask, goal_box, fb, cell, dil, bound)

    @staticmethod
    def _connected(dom: np.ndarray, goal: np.ndarray, a: tuple[int, int]) -> bool:
        """Whether the FMM front from `goal` reaches cell `a` through `dom` (fmm_distance's
        own rule: the 4-connected piece of the domain that holds `a` holds a goal cell)."""
        if not goal.any():
            return False
        if goal[a]:
            return True
        _, labels = cv2.connectedComponents(dom.view(np.uint8), connectivity=4)
        return bool((labels[goal] == labels[a]).any())

    def _band_box(self, goal_box, box, cell, hint_m: float):
        """(B, crop): a bound B on the field from a hint at the agent's distance (plus
        slack), and the crop of `box` that holds every cell within B of the goal plus
        lookahead_cells (None when it misses the agent)."""
        c = self.config
        bound = 1.1 * hint_m + 2 * c.lookahead_cells * c.cell_size_m
        k = int(math.ceil(bound / c.cell_size_m)) + c.lookahead_cells + 3
        g0, g1, h0, h1 = goal_box
        bb = (max(g0 - k, box[0]), min(g1 + k + 1, box[1]), max(h0 - k, box[2]), min(h1 + k + 1, box[3]))
        if not (bb[0] <= cell[0] < bb[1] and bb[2] <= cell[1] < bb[3]):
            return bound, None
        return bound, bb

    def _band(self, obstacle, explored, goal_mask, goal_box, bb, cell, dil, bound) -> dict | None:
        """The exact fine field where it is at most `bound`, from the crop `bb` of _band_box,
        or None when the agent lies beyond the bound. Every cell whose field is <= B lies
        within B (plus a cell) of a goal cell, and the FMM value of a cell depends only on
        cells of lower value, so the field in the crop equals the field in the whole crop
        wherever it is <= B (and is set to inf beyond): the agent's distance, the short-term
        goal (always a cell below the agent's value, in sight within lookahead_cells) and
        the STOP rule are the same."""
        dom, goal = self._goal_domain(obstacle, explored, goal_mask, goal_box, bb, cell, dil)
        field = fmm_distance(goal, dom, self.config.cell_size_m)
        field[field > bound] = np.inf
        if not math.isfinite(float(field[cell[0] - bb[0], cell[1] - bb[2]])):
            return None
        return {"box": bb, "field": field, "dom": dom, "coarse": False}

    def _coarse(self, dom, goal, a, box, bound: float = math.inf, fill_steps: int = _FILL_STEPS) -> np.ndarray | None:
        """The field on the 2x coarser grid, upsampled to the fine crop `box` and inf off
        the fine domain; None when the coarse grid cuts the agent off from the goal (a
        passage only the fine grid keeps open). A coarse cell is a goal when any of its 4
        fine cells is, in the domain when 2 of them are (see _pool_free) or when the trail
        crosses it (the 4-connected trail stays a 4-connected chain of coarse cells: the
        agent is not cut off from where it walked, e.g. among collision marks); the
        agent's coarse cell is always free. With a finite `bound` the field is inf
        beyond it (as in _band)."""
        h, w = dom.shape
        H, W = h + (h & 1), w + (w & 1)
        dp = np.zeros((H, W), dtype=bool)
        gp = np.zeros((H, W), dtype=bool)
        tp = np.zeros((H, W), dtype=bool)
        dp[:h, :w] = dom
        gp[:h, :w] = goal
        tp[:h, :w] = self._trail[box[0] : box[1], box[2] : box[3]].view(bool)
        dc = _pool_free(dp) | _pool_any(tp)
        gc = _pool_any(gp)
        ac = (a[0] // 2, a[1] // 2)
        dc[ac] = True
        fc = fmm_distance(gc, dc, 2 * self.config.cell_size_m)
        if not math.isfinite(float(fc[ac])):
            return None
        # The front starts at the coarse sources' edge, half a coarse cell out, where the
        # fine one starts half a fine cell out: add the difference.
        fc[fc > 0] += 0.5 * self.config.cell_size_m
        field = _upsample2(fc, (h, w))
        field[~dom] = np.inf
        field[goal] = 0.0
        if not math.isfinite(float(field[a])):
            return None
        # The fine domain cells no coarse cell covers (a cell-wide fringe along the walls)
        # take their nearest 4-neighbour's value plus a step, a few steps deep.
        missing = dom & np.isinf(field)
        n = np.count_nonzero(missing)
        for _ in range(fill_steps):
            if n == 0:
                break
            step = cv2.erode(field, _CROSS)
            step += self.config.cell_size_m
            np.copyto(field, step, where=missing)
            missing &= np.isinf(field)
            n, was = np.count_nonzero(missing), n
            if n == was:  # the rest lies in pieces of the domain the front never reaches
                break
        if math.isfinite(bound):
            field[field > bound] = np.inf
        return field

    def _coarse_from(self, dom: np.ndarray, a: tuple[int, int], box) -> np.ndarray | None:
        """distance_from_agent's field on the 2x coarser grid (see _coarse), or None. Finite
        on exactly the cells the fine field reaches (the agent's 4-connected piece of the
        domain): where _coarse's fringe fill leaves one of them out (a passage the coarse
        grid closes) the fine field is computed instead."""
        _, labels = cv2.connectedComponents(dom.view(np.uint8), connectivity=4)
        piece = labels == labels[a]
        src = np.zeros_like(piece)
        src[a] = True
        field = self._coarse(piece, src, a, box)
        if field is None:
            return None
        field[a] = 0.0
        return None if (piece & np.isinf(field)).any() else field

    def _refine_near(self, field: np.ndarray, dom: np.ndarray, a: tuple[int, int]) -> None:
        """Overwrite a coarse distance_from_agent field with the exact fine one wherever
        that is within stop_radius_m + 1 m of the agent, from a crop around it (the _band
        argument, with the agent as the source): a goal picked there is planned on the fine
        field, and must not be found within the stop radius at once."""
        c = self.config
        bound = c.stop_radius_m + _FINE_NEAR_GOAL_M
        k = int(math.ceil(bound / c.cell_size_m)) + 3
        r0, r1 = max(a[0] - k, 0), min(a[0] + k + 1, dom.shape[0])
        c0, c1 = max(a[1] - k, 0), min(a[1] + k + 1, dom.shape[1])
        src = np.zeros((r1 - r0, c1 - c0), dtype=bool)
        src[a[0] - r0, a[1] - c0] = True
        fine = fmm_distance(src, dom[r0:r1, c0:c1], c.cell_size_m)
        win = field[r0:r1, c0:c1]
        # the cells beyond the bound are known to be beyond it
        win[...] = np.where(fine <= bound, fine, np.maximum(win, bound))

    def _near(self, obstacle: np.ndarray, cell: tuple[int, int]) -> np.ndarray:
        """The obstacle cells within one forward step (plus the dilation) of a cell: a new
        obstacle there may block the next step; one farther away is in this window before
        the agent can reach it, or is met by the next scheduled replan."""
        c = self.config
        k = c.lookahead_cells + int(math.ceil(c.obstacle_dilation_cells)) + 1
        return obstacle[max(cell[0] - k, 0) : cell[0] + k + 1, max(cell[1] - k, 0) : cell[1] + k + 1]

    def _reusable(self, obstacle: np.ndarray, goal: np.ndarray, cell: tuple[int, int]) -> dict | None:
        """The cached field, if it is still valid for this step (see replan_every_steps)."""
        ch = self._cached
        if ch is None or ch["age"] >= self.config.replan_every_steps or ch["collisions"] != self._collisions:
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
        if ch["coarse"] and d <= self.config.stop_radius_m + _FINE_NEAR_GOAL_M:
            return None  # near the goal: replan on the fine grid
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
            # the segment lies within its end points' box
            self._marks_box = _union(self._marks_box, (min(last[0], cell[0]), max(last[0], cell[0]), min(last[1], cell[1]), max(last[1], cell[1])))
        self._trail[cell] = 1
        self._marks_box = _union(self._marks_box, (cell[0], cell[0], cell[1], cell[1]))
        self._last_cell = cell

    def _box(self, boxes: list, cell: tuple[int, int]) -> tuple[int, int, int, int]:
        """(r0, r1, c0, c1): the crop holding the agent, the given masks' boxes (inclusive,
        None for an empty mask), the collision marks and the trail, plus the margin. The
        marks' and the trail's box is kept up to date as they are drawn."""
        r0, r1, c0, c1 = cell[0], cell[0], cell[1], cell[1]
        for b in [*boxes, self._marks_box]:
            if b is not None:
                r0, r1, c0, c1 = min(r0, b[0]), max(r1, b[1]), min(c0, b[2]), max(c1, b[3])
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
            grown = cv2.dilate(blocked.view(np.uint8), _kernel(dilation_cells)).view(bool)
        inner = (slice(r0 - R0, r1 - R0), slice(c0 - C0, c1 - C0))
        free = ~blocked[inner]
        dom = ~grown[inner] | self._trail[r0:r1, c0:c1].view(bool)
        k = self.config.agent_clear_cells
        ar, ac = cell[0] - r0, cell[1] - c0
        dom[max(ar - k, 0) : ar + k + 1, max(ac - k, 0) : ac + k + 1] = True
        return dom | corner_bridges(dom, free), free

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

"""What the FMM planner learns by walking, beyond the map: collision marks, the trail,
and the progress counter towards the current goal (datagen/explore/planner.py).

- A collision mark is a few cells just past the agent's body, drawn after a blocked
  forward step; the marks are obstacles to the planner, dilated like the map's.
- The trail is the 4-connected chain of cells the agent's centre has walked: it is always
  free, so that a noisy map can never wall the agent in where it has walked. The marks
  win over it: a trail cell under a mark is blocked (and a coarse cell holding a mark
  is not opened by the trail), else a bump where the trail crosses an obstacle that the
  map does not show (the trail passed there before the obstacle was hit, or beside it
  before a widened mark covered it) leaves the old path open, and the agent bumps there
  again and again (97 collisions in one data generation episode). The small square
  around the agent stays free whatever the marks say, so it is never boxed in.
- The planning domain (where the agent's centre may go) is built here from the map, the
  marks, the trail and that square.
"""

from __future__ import annotations

import math
from functools import lru_cache

import cv2
import numpy as np

from datagen.world.geodesic import corner_bridges
from datagen.world.topdown import disk_kernel

Box = tuple[int, int, int, int]  # (r0, r1, c0, c1): inclusive for masks, half-open for crops


@lru_cache(maxsize=16)
def dilation_kernel(radius_cells: float) -> np.ndarray:
    return disk_kernel(radius_cells)


def mask_bbox(m: np.ndarray) -> Box | None:
    """(r0, r1, c0, c1), inclusive, of a bool mask's cells (None when empty), by cv2."""
    u = np.ascontiguousarray(m, dtype=bool).view(np.uint8)
    x, y, w, h = cv2.boundingRect(u)
    return None if w == 0 else (y, y + h - 1, x, x + w - 1)


def union(a: Box | None, b: Box | None) -> Box | None:
    if a is None:
        return b
    if b is None:
        return a
    return min(a[0], b[0]), max(a[1], b[1]), min(a[2], b[2]), max(a[3], b[3])


class WalkMarks:
    """The collision marks and the trail of one episode, on the map's grid. `config` is a
    PlannerConfig (its cell, agent, collision, dilation and crop fields are read)."""

    def __init__(self, config, shape: tuple[int, int]) -> None:
        self.config = config
        self.reset(shape)

    def reset(self, shape: tuple[int, int]) -> None:
        self.shape = (int(shape[0]), int(shape[1]))
        self.collision_map = np.zeros(self.shape, dtype=bool)
        self.trail = np.zeros(self.shape, dtype=np.uint8)  # uint8 for cv2.line
        self.box: Box | None = None  # inclusive, of the trail and the marks
        self.collisions = 0  # marks drawn so far: a cached field older than one is stale
        self._last_cell: tuple[int, int] | None = None
        self._last_collision: tuple[int, int] | None = None
        self._collision_width = 1

    def cell(self, agent_rc) -> tuple[int, int]:
        """The map cell of a continuous position, clipped to the map."""
        r = min(max(int(math.floor(agent_rc[0])), 0), self.shape[0] - 1)
        q = min(max(int(math.floor(agent_rc[1])), 0), self.shape[1] - 1)
        return r, q

    def record_collision(self, agent_rc, heading_deg: float) -> None:
        """Mark the cells just ahead of the agent's body, `collision_length_cells` deep,
        1, 3, 5 wide while it keeps bumping at the same spot (SemExp)."""
        c = self.config
        cell = self.cell(agent_rc)
        same = self._last_collision is not None and max(abs(a - b) for a, b in zip(cell, self._last_collision)) <= 1
        self._collision_width = min(self._collision_width + 2, c.collision_max_width_cells) if same else 1
        self._last_collision = cell
        self.collisions += 1
        h = math.radians(heading_deg)
        fwd, side = np.array([math.sin(h), math.cos(h)]), np.array([math.cos(h), -math.sin(h)])
        w = self._collision_width
        for i in range(c.collision_length_cells):
            for j in range(w):
                p = np.asarray(agent_rc, float) + (c.collision_offset_cells + i) * fwd + (j - w // 2) * side
                r, q = int(math.floor(p[0])), int(math.floor(p[1]))
                if 0 <= r < self.shape[0] and 0 <= q < self.shape[1]:
                    self.collision_map[r, q] = True
                    self.box = union(self.box, (r, r, q, q))

    def visit(self, cell: tuple[int, int]) -> None:
        """Extend the trail by the segment just walked; a jump longer than two forward
        steps is a reset or a relocalisation, not a walk, and draws nothing."""
        last = self._last_cell
        if last is not None and max(abs(cell[0] - last[0]), abs(cell[1] - last[1])) <= 2 * self.config.lookahead_cells:
            # 4-connected, because the FMM stencil never crosses a corner-only link
            cv2.line(self.trail, (last[1], last[0]), (cell[1], cell[0]), 1, lineType=4)
            # the segment lies within its end points' box
            self.box = union(self.box, (min(last[0], cell[0]), max(last[0], cell[0]), min(last[1], cell[1]), max(last[1], cell[1])))
        self.trail[cell] = 1
        self.box = union(self.box, (cell[0], cell[0], cell[1], cell[1]))
        self._last_cell = cell

    def crop_box(self, boxes: list, cell: tuple[int, int]) -> Box:
        """(r0, r1, c0, c1), half-open: the crop holding the agent, the given masks' boxes
        (inclusive, None for an empty mask), the marks and the trail, plus the margin. The
        marks' and the trail's box is kept up to date as they are drawn."""
        r0, r1, c0, c1 = cell[0], cell[0], cell[1], cell[1]
        for b in [*boxes, self.box]:
            if b is not None:
                r0, r1, c0, c1 = min(r0, b[0]), max(r1, b[1]), min(c0, b[2]), max(c1, b[3])
        g = self.config.crop_margin_cells
        return max(r0 - g, 0), min(r1 + g + 1, self.shape[0]), max(c0 - g, 0), min(c1 + g + 1, self.shape[1])

    def open_trail(self, box: Box) -> np.ndarray:
        """bool crop: the trail cells that open the domain, those outside the marks."""
        r0, r1, c0, c1 = box
        return self.trail[r0:r1, c0:c1].view(bool) & ~self.collision_map[r0:r1, c0:c1]

    def domain(self, obstacle, explored, box: Box, cell: tuple[int, int], dilation_cells: float) -> tuple[np.ndarray, np.ndarray]:
        """(traversable, raw free) inside `box`: where the agent's centre may go (outside
        the dilated obstacles and marks, or on the trail outside the marks, or in the
        square around the agent), and the cells that are neither obstacle nor mark."""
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
            grown = cv2.dilate(blocked.view(np.uint8), dilation_kernel(dilation_cells)).view(bool)
        inner = (slice(r0 - R0, r1 - R0), slice(c0 - C0, c1 - C0))
        free = ~blocked[inner]
        dom = ~grown[inner] | self.open_trail(box)
        k = self.config.agent_clear_cells
        ar, ac = cell[0] - r0, cell[1] - c0
        dom[max(ar - k, 0) : ar + k + 1, max(ac - k, 0) : ac + k + 1] = True
        return dom | corner_bridges(dom, free), free


class Progress:
    """Steps towards the current goal, and steps since the distance last improved."""

    def __init__(self, config) -> None:
        self.config = config
        self.reset()

    def reset(self) -> None:
        self.best_m = math.inf
        self.no_progress_steps = 0
        self.goal_steps = 0

    @property
    def failed(self) -> bool:
        c = self.config
        return self.no_progress_steps >= c.max_no_progress_steps or self.goal_steps >= c.max_goal_steps

    def count(self, d: float) -> None:
        """Progress = a new best distance by at least min_progress_m. When the map changes
        under the agent (a wall seen, a collision marked) the distance jumps up; the best is
        then re-based to the new value so that walking the detour counts as progress, but
        the counter is not reset by the jump itself."""
        c = self.config
        self.goal_steps += 1
        if math.isfinite(d) and d < self.best_m - c.min_progress_m:
            self.best_m = d
            self.no_progress_steps = 0
            return
        if math.isfinite(d) and d > self.best_m + c.min_progress_m:
            self.best_m = d
        self.no_progress_steps += 1

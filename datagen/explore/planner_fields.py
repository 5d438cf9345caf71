"""The FMM fields of the planner (datagen/explore/planner.py), computed as cheaply as they may be.

The FMM is most of a step's cost in data generation, so a plan step's field from the goal
is, in order of preference (GoalFields.field):
- the exact fine field in a small crop around a nearby goal, when a hint bounds the
  distance (band_box / band: the field inside is the whole crop's wherever it is below
  the bound);
- a field on a 2x coarser grid (10 cm cells, ~4x cheaper; coarse_field), for a crop of
  more than PlannerConfig.coarse_above_cells cells, replaced by the exact band near the
  goal, where the STOP rule reads the distance;
- the fine field over the whole crop.
Reachability is decided by the fine domain's 4-connected pieces, so an unreachable goal
costs no FMM. distance_from_agent's field (GoalFields.from_agent) goes coarse the same
way, exact near the agent.

Every FMM of the planner runs here (tests count them by patching this module's
fmm_distance).
"""

from __future__ import annotations

import math

import cv2
import numpy as np

from datagen.explore.planner_state import Box, WalkMarks, dilation_kernel
from datagen.world.geodesic import fmm_distance

# How close to the goal (beyond the stop radius) a coarse field is never used: the STOP
# rule and the last steps read the exact fine distance there.
FINE_NEAR_GOAL_M = 1.0

# How deep coarse_to_fine fills the fine cells that no coarse cell covers: the fringe
# along the walls is 1-2 cells wide; distance_from_agent, which must reach every cell,
# fills deeper.
_FILL_STEPS = 6
_CROSS = cv2.getStructuringElement(cv2.MORPH_CROSS, (3, 3))


def area(box: Box) -> int:
    return (box[1] - box[0]) * (box[3] - box[2])


def _pool_free(dp: np.ndarray) -> np.ndarray:
    """The coarse domain of a fine one (even shape): a coarse cell is in it when at least
    2 of its 4 fine cells are. Requiring all 4 shifts every wall by up to a fine cell and
    narrows every passage by two (the agent's distance grows and its short-term goal
    changes); requiring 1 opens the coarse front through non-domain strips up to 2 fine
    cells thick (shortcuts through walls). With 2 of 4 neither happens, because the dilated
    obstacles are at least 2 x fallback_dilation_cells + 1 thick (the figures on data
    generation maps: reports/2026-12-13-benchmarks.md)."""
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


def coarse_to_fine(dom, goal, a, trail, marks, cell_size_m: float, bound: float = math.inf, fill_steps: int = _FILL_STEPS) -> np.ndarray | None:
    """The field from `goal` on the 2x coarser grid, upsampled to the fine crop and inf
    off the fine domain; None when the coarse grid cuts the agent (fine cell `a`) off
    from the goal (a passage only the fine grid keeps open). A coarse cell is a goal when
    any of its 4 fine cells is, in the domain when 2 of them are (see _pool_free) or when
    the open `trail` crosses it (the 4-connected trail stays a 4-connected chain of
    coarse cells: the agent is not cut off from where it walked), but never when it holds
    a collision mark (`marks`; else two coarse cells that each hold a bit of a cut trail
    would join across the mark); the agent's coarse cell is always free. With a finite
    `bound` the field is inf beyond it (as in GoalFields.band)."""
    h, w = dom.shape
    H, W = h + (h & 1), w + (w & 1)
    dp, gp, tp, mp = (np.zeros((H, W), dtype=bool) for _ in range(4))
    dp[:h, :w] = dom
    gp[:h, :w] = goal
    tp[:h, :w] = trail
    mp[:h, :w] = marks
    dc = (_pool_free(dp) | _pool_any(tp)) & ~_pool_any(mp)
    gc = _pool_any(gp)
    ac = (a[0] // 2, a[1] // 2)
    dc[ac] = True
    fc = fmm_distance(gc, dc, 2 * cell_size_m)
    if not math.isfinite(float(fc[ac])):
        return None
    # The front starts at the coarse sources' edge, half a coarse cell out, where the
    # fine one starts half a fine cell out: add the difference.
    fc[fc > 0] += 0.5 * cell_size_m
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
        step += cell_size_m
        np.copyto(field, step, where=missing)
        missing &= np.isinf(field)
        n, was = np.count_nonzero(missing), n
        if n == was:  # the rest lies in pieces of the domain the front never reaches
            break
    if math.isfinite(bound):
        field[field > bound] = np.inf
    return field


def connected(dom: np.ndarray, goal: np.ndarray, a: tuple[int, int]) -> bool:
    """Whether the FMM front from `goal` reaches cell `a` through `dom` (fmm_distance's
    own rule: the 4-connected piece of the domain that holds `a` holds a goal cell)."""
    if not goal.any():
        return False
    if goal[a]:
        return True
    _, labels = cv2.connectedComponents(dom.view(np.uint8), connectivity=4)
    return bool((labels[goal] == labels[a]).any())


class GoalFields:
    """The planner's FMM fields over domains built by `marks` (a WalkMarks, reset in place
    between episodes); `config` is the PlannerConfig."""

    def __init__(self, config, marks: WalkMarks) -> None:
        self.config = config
        self.marks = marks

    def _coarse(self, dom, goal, a, box, bound: float = math.inf, fill_steps: int = _FILL_STEPS) -> np.ndarray | None:
        r0, r1, c0, c1 = box
        marks = self.marks.collision_map[r0:r1, c0:c1]
        return coarse_to_fine(dom, goal, a, self.marks.open_trail(box), marks, self.config.cell_size_m, bound, fill_steps)

    # -- distance_from_agent ---------------------------------------------------------------
    def from_agent(self, dom: np.ndarray, a: tuple[int, int], box: Box) -> np.ndarray:
        """The field from the agent's cell `a` over the crop's domain: coarse on a large
        crop (exact near the agent), else fine."""
        c = self.config
        field = None
        if c.coarse_above_cells and dom.size > c.coarse_above_cells:
            field = self._coarse_from(dom, a, box)
        if field is None:
            src = np.zeros_like(dom)
            src[a] = True
            return fmm_distance(src, dom, c.cell_size_m)
        self._refine_near(field, dom, a)
        return field

    def _coarse_from(self, dom: np.ndarray, a: tuple[int, int], box: Box) -> np.ndarray | None:
        """The coarse field from the agent, or None. Finite on exactly the cells the fine
        field reaches (the agent's 4-connected piece of the domain): where the fringe fill
        leaves one of them out (a passage the coarse grid closes) the fine field is
        computed instead."""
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
        """Overwrite a coarse field from the agent with the exact fine one wherever that is
        within stop_radius_m + 1 m of the agent, from a crop around it (the band argument,
        with the agent as the source): a goal picked there is planned on the fine field,
        and must not be found within the stop radius at once."""
        c = self.config
        bound = c.stop_radius_m + FINE_NEAR_GOAL_M
        k = int(math.ceil(bound / c.cell_size_m)) + 3
        r0, r1 = max(a[0] - k, 0), min(a[0] + k + 1, dom.shape[0])
        c0, c1 = max(a[1] - k, 0), min(a[1] + k + 1, dom.shape[1])
        src = np.zeros((r1 - r0, c1 - c0), dtype=bool)
        src[a[0] - r0, a[1] - c0] = True
        fine = fmm_distance(src, dom[r0:r1, c0:c1], c.cell_size_m)
        win = field[r0:r1, c0:c1]
        # the cells beyond the bound are known to be beyond it
        win[...] = np.where(fine <= bound, fine, np.maximum(win, bound))

    # -- plan ----------------------------------------------------------------------------
    def goal_domain(self, obstacle, explored, goal_mask, goal_box, box, cell, dil) -> tuple[np.ndarray, np.ndarray]:
        """(domain, goal) inside `box` under a dilation. The front must be able to leave
        the goal: goal cells inside obstacles (an object) or in the dilated band (a frontier
        by a wall) reach out through the raw free cells near them, as the ground truth does
        (datagen/world/geodesic.py)."""
        goal = goal_mask[box[0] : box[1], box[2] : box[3]]
        dom, free = self.marks.domain(obstacle, explored, box, cell, dil)
        dom |= goal
        if goal_box is not None:
            # dilate only around the goal's cells (+ the kernel's radius)
            k = int(math.floor(dil + 1.0))
            r0, r1 = max(goal_box[0] - k - box[0], 0), min(goal_box[1] + k + 1 - box[0], dom.shape[0])
            c0, c1 = max(goal_box[2] - k - box[2], 0), min(goal_box[3] + k + 1 - box[2], dom.shape[1])
            if r0 < r1 and c0 < c1:
                near = cv2.dilate(goal[r0:r1, c0:c1].view(np.uint8), dilation_kernel(dil + 1.0), borderType=cv2.BORDER_CONSTANT, borderValue=0).view(bool)
                dom[r0:r1, c0:c1] |= near & free[r0:r1, c0:c1]
        return dom, goal

    def band_box(self, goal_box, box, cell, hint_m: float):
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

    def band(self, obstacle, explored, goal_mask, goal_box, bb, cell, dil, bound) -> dict | None:
        """The exact fine field where it is at most `bound`, from the crop `bb` of band_box,
        or None when the agent lies beyond the bound. Every cell whose field is <= B lies
        within B (plus a cell) of a goal cell, and the FMM value of a cell depends only on
        cells of lower value, so the field in the crop equals the field in the whole crop
        wherever it is <= B (and is set to inf beyond): the agent's distance, the short-term
        goal (always a cell below the agent's value, in sight within lookahead_cells) and
        the STOP rule are the same."""
        dom, goal = self.goal_domain(obstacle, explored, goal_mask, goal_box, bb, cell, dil)
        field = fmm_distance(goal, dom, self.config.cell_size_m)
        field[field > bound] = np.inf
        if not math.isfinite(float(field[cell[0] - bb[0], cell[1] - bb[2]])):
            return None
        return {"box": bb, "field": field, "dom": dom, "coarse": False}

    def field(self, obstacle, explored, goal_mask, goal_box, box, cell, hint, coarse: bool = True) -> dict:
        """The FMM field from the goal over the planning domain inside `box` (or a smaller
        crop of it), under the full dilation, or the fallback one where the full one cuts
        the agent off: {"box", "field", "dom", "coarse"}.

        In order: the exact fine field in a band around the goal when a hint bounds the
        distance and the band is small; the coarse field (in that band when it is smaller
        than `box`, else in `box`), refined to the fine band near the goal; the fine field
        in `box`. Whether the agent is cut off is decided by the 4-connected pieces of the
        fine domain (the FMM stencil's connectivity), so an unreachable goal costs no FMM.
        `coarse=False`: never the coarse field."""
        c = self.config
        out = None
        big = coarse and bool(c.coarse_above_cells) and area(box) > c.coarse_above_cells
        for dil in dict.fromkeys((c.obstacle_dilation_cells, c.fallback_dilation_cells)):
            if hint is not None:
                bound, bb = self.band_box(goal_box, box, cell, hint)
                if bb is not None and 3 * area(bb) <= area(box):
                    band = self.band(obstacle, explored, goal_mask, goal_box, bb, cell, dil, bound)
                    if band is not None:
                        return band
                elif bb is not None and big and 5 * area(bb) <= 4 * area(box):
                    band = self.coarse_field(obstacle, explored, goal_mask, goal_box, box, bb, cell, dil, bound)
                    if band is not None:
                        return band
            dom, goal = self.goal_domain(obstacle, explored, goal_mask, goal_box, box, cell, dil)
            a = (cell[0] - box[0], cell[1] - box[2])
            out = {"box": box, "field": None, "dom": dom, "coarse": False}
            if not connected(dom, goal, a):
                continue
            if big:
                coarse = self.coarse_field(obstacle, explored, goal_mask, goal_box, box, box, cell, dil, math.inf, dom, goal)
                if coarse is not None:
                    return coarse
            out["field"] = fmm_distance(goal, dom, c.cell_size_m)
            return out
        # unreachable under every dilation: the field is never read past the agent's cell
        out["field"] = np.full(out["dom"].shape, np.inf, dtype=np.float32)
        return out

    def coarse_field(self, obstacle, explored, goal_mask, goal_box, box, bb, cell, dil, bound, dom=None, goal=None) -> dict | None:
        """The coarse field in the crop `bb` of `box` (inf where above `bound`, a band as in
        band()), or the fine band near the goal, where the STOP rule reads the distance;
        None when the coarse grid (or the crop) cuts the agent off."""
        c = self.config
        a = (cell[0] - bb[0], cell[1] - bb[2])
        if dom is None:
            dom, goal = self.goal_domain(obstacle, explored, goal_mask, goal_box, bb, cell, dil)
            if not connected(dom, goal, a):  # connected in the crop: connected in `box`
                return None
        field = self._coarse(dom, goal, a, bb, bound, fill_steps=2)
        if field is None:
            return None
        d = float(field[a])
        if not math.isfinite(d):
            return None
        if d > c.stop_radius_m + FINE_NEAR_GOAL_M:
            return {"box": bb, "field": field, "dom": dom, "coarse": True}
        bound, fb = self.band_box(goal_box, box, cell, d)
        return None if fb is None else self.band(obstacle, explored, goal_mask, goal_box, fb, cell, dil, bound)

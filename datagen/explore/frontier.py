"""Exploration frontier and B_exp (DESIGN.md section 3) on the agent's map.

Frontier: explored, non-obstacle cells 4-adjacent to an unexplored cell. B_exp: every
cell (of any kind) whose centre lies within 1 m (datagen.spec's frontier radius; Euclidean,
cell centres) of a frontier cell centre; the training loss and the strategies' goal choice
live there.

Both are image operations (cv2), a fraction of a millisecond at 240 x 240, so callers
recompute them every step instead of tracking changes; B_exp works on the explored cells'
box only, so a large global map that is mostly unexplored costs no more.
"""

from __future__ import annotations

import math

import cv2
import numpy as np

from datagen.spec import SPEC

_CROSS = cv2.getStructuringElement(cv2.MORPH_CROSS, (3, 3))
# cv2's precise distance transform is exact Euclidean but float32: a cell at exactly
# the radius (e.g. 20 cells = 1 m straight along an axis) may come out a hair above it.
_RADIUS_TOLERANCE_CELLS = 1e-3


def frontier_mask(explored: np.ndarray, obstacle: np.ndarray, edge_is_unexplored: bool = False) -> np.ndarray:
    """bool (H, W): explored, non-obstacle cells with an unexplored 4-neighbour.

    Cells beyond the map's edge count as explored by default (the global map covers the
    whole house, so nothing lies past it); pass edge_is_unexplored=True for a map window
    whose edge cuts through space the agent could still see.
    """
    explored = np.asarray(explored, dtype=bool)
    obstacle = np.asarray(obstacle, dtype=bool)
    if explored.shape != obstacle.shape:
        raise ValueError(f"explored {explored.shape} and obstacle {obstacle.shape} differ in shape")
    unexplored = (~explored).astype(np.uint8)
    border = 1 if edge_is_unexplored else 0
    touches = cv2.dilate(unexplored, _CROSS, borderType=cv2.BORDER_CONSTANT, borderValue=border).astype(bool)
    return explored & ~obstacle & touches


def near_frontier_mask(
    explored: np.ndarray,
    obstacle: np.ndarray,
    radius_m: float = SPEC.map.frontier_radius_m,
    cell_size_m: float = SPEC.map.cell_size_m,
    edge_is_unexplored: bool = False,
) -> np.ndarray:
    """bool (H, W): B_exp, every cell within radius_m of a frontier cell (centre to centre).

    Empty when there is no frontier (a fully explored or a blank map).
    """
    if radius_m < 0:
        raise ValueError(f"radius_m must be >= 0, got {radius_m}")
    if cell_size_m <= 0:
        raise ValueError(f"cell_size_m must be > 0, got {cell_size_m}")
    explored = np.asarray(explored, dtype=bool)
    obstacle = np.asarray(obstacle, dtype=bool)
    if explored.shape != obstacle.shape:  # before the crop, which would make them agree
        raise ValueError(f"explored {explored.shape} and obstacle {obstacle.shape} differ in shape")
    out = np.zeros(explored.shape, dtype=bool)
    rows, cols = np.flatnonzero(explored.any(axis=1)), np.flatnonzero(explored.any(axis=0))
    if not len(rows):
        return out
    # Frontier cells are explored, so B_exp lies within the radius of the explored cells'
    # box: the work is done on that box plus a margin (a global map is mostly unexplored),
    # with the same result as on the whole map. Every explored cell lies at least the
    # margin inside the crop unless the crop stops at the map's own edge, so the crop's
    # edge plays a part (edge_is_unexplored) only where it is the map's.
    pad = int(math.ceil(radius_m / cell_size_m)) + 2
    h, w = explored.shape
    r0, r1, c0, c1 = max(rows[0] - pad, 0), min(rows[-1] + pad + 1, h), max(cols[0] - pad, 0), min(cols[-1] + pad + 1, w)
    front = frontier_mask(explored[r0:r1, c0:c1], obstacle[r0:r1, c0:c1], edge_is_unexplored)
    if not front.any():
        return out
    # distanceTransform measures from each non-zero pixel to the nearest zero pixel, so the
    # frontier must be the zeros.
    dist_cells = cv2.distanceTransform((~front).astype(np.uint8), cv2.DIST_L2, cv2.DIST_MASK_PRECISE)
    out[r0:r1, c0:c1] = dist_cells <= radius_m / cell_size_m + _RADIUS_TOLERANCE_CELLS
    return out

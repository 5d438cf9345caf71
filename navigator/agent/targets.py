"""Which map cells the navigator takes for its goal object, as pure functions on arrays:
per-frame votes of the goal category, the pieces big enough to trust, and the goal region
(the object with the low furniture it stands on). The rules and their reasons are in
navigator.agent.config.NavigatorConfig (target_min_votes, target_min_vote_fraction,
min_target_cells, support_reach_m).
"""

from __future__ import annotations

import math

import cv2
import numpy as np

from datagen.explore.planner_state import dilation_kernel, mask_bbox

_BOX3 = np.ones((3, 3), np.uint8)


def add_votes(votes: np.ndarray, band_votes: np.ndarray, labels: np.ndarray, rows: np.ndarray, cols: np.ndarray,
              pix: np.ndarray) -> None:
    """Count one frame into `band_votes` (H, W) (the frames whose band points fell on a
    cell) and `votes` (categories, H, W) (the frames that labelled the cell so), each frame
    once per cell. rows, cols, pix: the frame's band points (map cells and flat pixel
    indices into `labels`). Labels of pixels at a mask's border do not count: a detector's
    mask bleeds over an object's silhouette onto whatever lies behind it."""
    if not len(rows):
        return
    inner = (cv2.erode(labels, _BOX3) == labels) & (cv2.dilate(labels, _BOX3) == labels)
    sem = np.where(inner, labels, -1).reshape(-1)[pix]
    n2 = band_votes.size
    cell = rows.astype(np.int64) * band_votes.shape[1] + cols
    band_votes.reshape(-1)[np.unique(cell)] += 1
    lab = sem >= 0
    if lab.any():
        votes.reshape(-1)[np.unique(sem[lab].astype(np.int64) * n2 + cell[lab])] += 1


def trusted_cells(votes: np.ndarray, band_votes: np.ndarray, min_votes: int, min_fraction: float) -> np.ndarray:
    """Cells seen as the category in >= min_votes frames and in >= min_fraction of the
    frames whose band points fell on them."""
    return (votes >= min_votes) & (votes >= min_fraction * band_votes)


def big_pieces(mask: np.ndarray, min_cells: int) -> np.ndarray:
    """The 8-connected pieces of `mask` of at least min_cells cells (none when the whole
    mask is smaller)."""
    if int(mask.sum()) < min_cells:
        return np.zeros_like(mask)
    n, lab, stats, _ = cv2.connectedComponentsWithStats(mask.view(np.uint8), connectivity=8)
    keep = np.flatnonzero(stats[1:, cv2.CC_STAT_AREA] >= min_cells) + 1
    return np.isin(lab, keep) if len(keep) < n - 1 else mask


def support_region(target: np.ndarray, obstacle: np.ndarray, tall: np.ndarray, reach_cells: float) -> np.ndarray:
    """`target` plus the low (obstacle, not tall) cells joined to it within reach_cells:
    what the object stands on, as the ground truth counts it. Tall cells, walls among them,
    are never added, so the region does not reach into the next room."""
    box = mask_bbox(target)
    k = int(math.floor(reach_cells))
    if box is None or k < 1:
        return target
    n = target.shape[0]
    r0, r1, c0, c1 = max(box[0] - k, 0), min(box[1] + k + 1, n), max(box[2] - k, 0), min(box[3] + k + 1, target.shape[1])
    t, tl = target[r0:r1, c0:c1], tall[r0:r1, c0:c1]
    low = obstacle[r0:r1, c0:c1] & ~tl & ~t
    cand = low & cv2.dilate(t.view(np.uint8), dilation_kernel(reach_cells)).view(bool)
    if not cand.any():
        return target
    # joined through gaps of up to 2 cells (a far table top is sampled in strips), but
    # never across a tall cell (a wall with low furniture on its other side)
    bridged = cv2.dilate((t | cand).view(np.uint8), _BOX3).view(bool) & (~tl | t)
    _, lab = cv2.connectedComponents(bridged.view(np.uint8), connectivity=8)
    joined = cand & np.isin(lab, np.unique(lab[t]))
    out = target.copy()
    out[r0:r1, c0:c1] |= joined
    return out


def nearest_cell(mask: np.ndarray, rc: tuple[float, float]) -> tuple[int, int] | None:
    """The cell of `mask` nearest to the continuous cell `rc` (the first on a tie); None if empty."""
    cells = np.argwhere(mask)
    if not len(cells):
        return None
    i = np.argmin(((cells - np.array(rc)) ** 2).sum(1))
    return int(cells[i, 0]), int(cells[i, 1])


def nearest_cell_m(mask: np.ndarray, rc, cell_size_m: float) -> float:
    """Straight-line distance (m) from the continuous position `rc` (cells, centres at
    +0.5) to the centre of the nearest cell of `mask`; inf when the mask is empty."""
    cells = np.argwhere(mask)
    if not len(cells):
        return math.inf
    d = cells + 0.5 - np.asarray(rc, float)
    return float(np.sqrt((d * d).sum(1).min()) * cell_size_m)


def plurality(votes: np.ndarray, k: int) -> np.ndarray:
    """bool (N,): whether category k has at least as many votes as every other category,
    for `votes` (categories, N) of N cells."""
    others = np.delete(votes, k, axis=0)
    return votes[k] >= others.max(axis=0)

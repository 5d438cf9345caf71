"""Geodesic ground-truth distance to each target category (DESIGN.md section 3), scikit-fmm.

Per target category c:
- zero on every cell of an object of category c and of the objects it stands on
  (the table under a tv, followed down the support chain);
- elsewhere, the shortest obstacle-free path of the agent to the nearest such cell,
  by the Fast Marching Method over the traversable area. The front must be able to leave
  the target, so the free floor within the agent's radius (plus a cell) of the target
  is part of the domain even where the agent's radius closes it;
- free floor cells that the agent's centre cannot occupy (closer than its radius to an
  obstacle) but that touch the reachable area take the distance of the nearest reachable
  cell plus the grid step to it (a few iterations of 8-neighbour relaxation), so the
  field is finite over all the free floor the agent can see around itself;
- +inf in every other obstacle, outside the floor, and wherever no target can be reached.

scikit-fmm returns a masked array: cells outside the domain or cut off from every source
are masked (with 0 under the mask), and values inside the zero contour are negative; both
are mapped here to the rules above, never read raw.
"""

from __future__ import annotations

import math

import cv2
import numpy as np
import skfmm

from datagen.world.categories import TARGET_CATEGORIES, semantic_index
from datagen.world.scene import Scene
from datagen.world.topdown import TopDownConfig, TopDownMaps, disk_kernel, object_footprint

_NEIGHBOURS = [(dy, dx) for dy in (-1, 0, 1) for dx in (-1, 0, 1) if (dy, dx) != (0, 0)]


def fmm_distance(sources: np.ndarray, domain: np.ndarray, cell_size_m: float) -> np.ndarray:
    """float32 geodesic distance (m) from `sources` through `domain` (both bool maps).

    0 on sources, the FMM distance on domain cells connected to a source, +inf elsewhere.
    """
    sources = np.asarray(sources, dtype=bool)
    domain = np.asarray(domain, dtype=bool) | sources
    out = np.full(sources.shape, np.inf, dtype=np.float32)
    if not sources.any():
        return out
    # Keep only domain pieces that hold a source: FMM never reaches the others, and skfmm
    # raises if a piece it is asked to solve has no zero contour at all. 4-connectivity,
    # because the FMM stencil is 4-neighbour: its front never passes a corner-only link.
    n, labels = cv2.connectedComponents(domain.astype(np.uint8), connectivity=4)
    reached = np.zeros(n, dtype=bool)
    reached[np.unique(labels[sources])] = True
    reached[0] = False
    solve = reached[labels]
    if (solve & ~sources).any():
        phi = np.where(sources, -1.0, 1.0)
        dist = skfmm.distance(np.ma.MaskedArray(phi, mask=~solve), dx=cell_size_m)
        valid = solve & ~np.ma.getmaskarray(dist)
        out[valid] = np.maximum(np.asarray(dist.data)[valid], 0.0)
    out[sources] = 0.0
    return out


def relax_into(dist: np.ndarray, region: np.ndarray, steps: int, cell_size_m: float) -> np.ndarray:
    """Extend finite distances into `region` cells by up to `steps` 8-neighbour moves.

    Moves only between cells of `region` or from already finite cells, so values never
    jump across an obstacle.
    """
    out = dist.copy()
    rows, cols = np.nonzero(region)
    if len(rows) == 0 or steps <= 0:
        return out
    h, w = out.shape
    padded = np.full((h + 2, w + 2), np.inf, dtype=np.float32)
    open_ = np.zeros((h + 2, w + 2), dtype=bool)  # cells a path may pass through
    for _ in range(steps):
        padded[1:-1, 1:-1] = out
        open_[1:-1, 1:-1] = region | np.isfinite(out)
        r, c = rows + 1, cols + 1
        best = out[rows, cols]
        for dy, dx in _NEIGHBOURS:
            cand = padded[r + dy, c + dx]
            if dy and dx:
                # no corner cutting: a diagonal step needs one of the two cells beside it open
                cand = np.where(open_[r + dy, c] | open_[r, c + dx], cand, np.inf)
                cand = cand + cell_size_m * math.sqrt(2.0)
            else:
                cand = cand + cell_size_m
            best = np.minimum(best, cand)
        if np.array_equal(best, out[rows, cols]):
            break
        out[rows, cols] = best
    return out


def supports_of(scene: Scene, object_ids) -> list[int]:
    """Ids of the objects that the given ones stand on, down the chain (a cup on a book on
    a table: the book and the table), sorted."""
    supports: set[int] = set()
    for oid in object_ids:
        sid = scene.objects[oid].support_id
        while sid is not None and sid not in supports:  # follow the chain, guard cycles
            supports.add(sid)
            sid = scene.objects[sid].support_id
    return sorted(supports)


def target_sources(scene: Scene, topdown: TopDownMaps, category: str) -> np.ndarray:
    """Cells where the distance to `category` is zero: its footprint and its supports'."""
    zero = topdown.semantic[semantic_index(category)].copy()
    for sid in supports_of(scene, [o.object_id for o in scene.objects_of(category)]):
        zero |= object_footprint(scene, sid, topdown.grid)
    return zero


def findable_ids(scene: Scene, category: str, band_m: tuple[float, float], min_overlap_m: float) -> list[int]:
    """Ids of the objects of `category` that reach at least `min_overlap_m` into the height
    band `band_m` (low, high) in which a SemExp-style mapper records semantics. A plant on a
    0.9 m counter or a tv hung above the camera lies outside the 0.25-0.89 m band: no map
    ever shows it, so a navigator can neither be guided to it nor know it has found it."""
    lo, hi = band_m
    if not lo < hi:
        raise ValueError(f"band_m must be (low, high) with low < high, got {band_m}")
    if min_overlap_m < 0:
        raise ValueError(f"min_overlap_m must be >= 0, got {min_overlap_m}")
    return [o.object_id for o in scene.objects_of(category)
            if min(o.bbox_max_m[2], hi) - max(o.bbox_min_m[2], lo) >= min_overlap_m]


def findable_distance_maps(
    scene: Scene,
    topdown: TopDownMaps,
    band_m: tuple[float, float],
    min_overlap_m: float,
    gt: np.ndarray | None = None,
    config: TopDownConfig | None = None,
    categories: tuple[str, ...] = TARGET_CATEGORIES,
) -> np.ndarray:
    """(len(categories), rows, cols) ground-truth distance to the findable instances of
    each category (`findable_ids`) and what they stand on; +inf where a category has none.
    `gt`, the distance to every instance (`target_distance_maps`), is reused for the
    categories whose instances are all findable; without it they are computed."""
    rows = []
    for t, category in enumerate(categories):
        ids = findable_ids(scene, category, band_m, min_overlap_m)
        if len(ids) == len(scene.objects_of(category)):
            rows.append(gt[t] if gt is not None else distance_map(target_sources(scene, topdown, category), topdown, config))
            continue
        sources = np.zeros(topdown.traversable.shape, bool)
        for oid in sorted(set(ids) | set(supports_of(scene, ids))):
            sources |= object_footprint(scene, oid, topdown.grid)
        rows.append(distance_map(sources, topdown, config) if sources.any() else np.full(sources.shape, np.inf, np.float32))
    return np.stack(rows).astype(np.float32, copy=False)


def corner_bridges(mask: np.ndarray, allowed: np.ndarray) -> np.ndarray:
    """Cells that join diagonal-only neighbours of `mask` through one of their two shared
    side cells (the first `allowed` one). The FMM stencil is 4-neighbour, so without them
    its front could not follow the agent through a pinch where traversable cells touch
    only at a corner."""
    out = np.zeros_like(mask, dtype=bool)
    m = mask
    # (a, b) diagonal pairs and their two side cells, for both diagonal directions
    for a, b, s1, s2, o1, o2 in (
        (m[:-1, :-1], m[1:, 1:], m[:-1, 1:], m[1:, :-1], (slice(None, -1), slice(1, None)), (slice(1, None), slice(None, -1))),
        (m[:-1, 1:], m[1:, :-1], m[:-1, :-1], m[1:, 1:], (slice(None, -1), slice(None, -1)), (slice(1, None), slice(1, None))),
    ):
        link = a & b & ~s1 & ~s2
        first = link & allowed[o1]
        out[o1] |= first
        out[o2] |= link & ~first & allowed[o2]
    return out


def fmm_domain(sources: np.ndarray, topdown: TopDownMaps, config: TopDownConfig | None = None) -> np.ndarray:
    """Where the front may travel: traversable cells (with the corner bridges between
    them), the sources, and the free floor within the agent's radius (plus a cell) of the
    sources, so that the front can leave them."""
    cfg = config or TopDownConfig()
    near = cv2.dilate(sources.astype(np.uint8), disk_kernel(cfg.agent_radius_cells + 1.0)).astype(bool)
    free = topdown.free
    return topdown.traversable | corner_bridges(topdown.traversable, free) | sources | (free & near)


def is_reachable(sources: np.ndarray, topdown: TopDownMaps, config: TopDownConfig | None = None) -> bool:
    """Whether the agent can walk to the sources from the traversable area (no FMM needed:
    the piece of the domain that holds a source must meet the traversable area)."""
    if not sources.any():
        return False
    domain = fmm_domain(sources, topdown, config)
    _, labels = cv2.connectedComponents(domain.astype(np.uint8), connectivity=4)
    pieces = np.setdiff1d(np.unique(labels[sources]), [0])
    return bool(np.isin(labels[topdown.traversable], pieces).any())


def distance_map(
    sources: np.ndarray, topdown: TopDownMaps, config: TopDownConfig | None = None
) -> np.ndarray:
    """Ground-truth distance (m) to the `sources` cells, by the rules of this module."""
    cfg = config or TopDownConfig()
    domain = fmm_domain(sources, topdown, cfg)
    dist = fmm_distance(sources, domain, cfg.cell_size_m)
    steps = int(math.ceil(cfg.agent_radius_cells)) + 1
    return relax_into(dist, topdown.free & ~domain, steps, cfg.cell_size_m)


def target_distance_maps(
    scene: Scene,
    topdown: TopDownMaps,
    config: TopDownConfig | None = None,
    categories: tuple[str, ...] = TARGET_CATEGORIES,
) -> np.ndarray:
    """(len(categories), rows, cols) float32 ground-truth distance per target category."""
    return np.stack([distance_map(target_sources(scene, topdown, c), topdown, config) for c in categories])

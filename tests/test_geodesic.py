"""Geodesic ground truth (datagen/world/geodesic.py) against an independent shortest-path search.

The reference is a Dijkstra over 8-neighbour moves (steps of 1 and sqrt(2) cells) over the
same domain from the same source cells. It and the FMM differ in three known ways, and the
comparison bounds say so:
- 8-neighbour paths overestimate a straight line by up to cos(22.5 deg) + (sqrt(2) - 1)
  sin(22.5 deg) = 1.0824 (at 22.5 deg to the axes), so the FMM may be that much shorter;
- the FMM measures from the target's edge (the zero contour lies half a cell out from the
  source cell centres), Dijkstra from the source cell centres: another half a cell.
- first-order FMM itself runs a few percent long around corners.
Hence, on cells farther than 1 m: dij / 1.0824 - c/2 - 5 mm <= fmm <= 1.05 dij, and the
median FMM / Dijkstra ratio lies between 1 / 1.0824 and 1.
"""

from __future__ import annotations

import math

import numpy as np
import pytest
from scipy import ndimage
from scipy.sparse import coo_matrix
from scipy.sparse.csgraph import dijkstra

from datagen.world.categories import LABEL_WALL, NUM_SEMANTIC, TARGET_CATEGORIES, target_index
from datagen.world.geodesic import (
    corner_bridges,
    distance_map,
    fmm_distance,
    is_reachable,
    relax_into,
    target_distance_maps,
    target_sources,
)
from datagen.world.houses import generate_house_with_topdown
from datagen.world.topdown import GridSpec, TopDownConfig, TopDownMaps, compute_topdown, object_footprint, traversable_from

C = 0.05
CFG = TopDownConfig()
# worst ratio of an 8-neighbour path to the straight line, at 22.5 deg to the axes
OCTILE = math.cos(math.radians(22.5)) + (math.sqrt(2) - 1) * math.sin(math.radians(22.5))


# --------------------------------------------------------------------------- references


def dijkstra8(passable: np.ndarray, seeds: np.ndarray, cell: float, corner_cut: bool = True) -> np.ndarray:
    """Shortest 8-neighbour path lengths through `passable` cells.

    `seeds` is a float map: finite where a path may start, with that initial length (0 on
    sources). Seed cells are passable. With corner_cut=False a diagonal move needs both
    orthogonal cells beside it to be passable.
    """
    seeds = np.asarray(seeds, dtype=float)
    start = np.isfinite(seeds)
    nodes = np.asarray(passable, bool) | start
    h, w = nodes.shape
    idx = np.full(nodes.shape, -1, dtype=np.int64)
    n = int(nodes.sum())
    idx[nodes] = np.arange(n)
    r, c = np.nonzero(nodes)
    src, dst, wt = [], [], []
    for dy, dx in ((0, 1), (1, 0), (1, 1), (1, -1)):
        r2, c2 = r + dy, c + dx
        ok = (r2 < h) & (c2 >= 0) & (c2 < w)
        ok[ok] = nodes[r2[ok], c2[ok]]
        if not corner_cut and dy and dx:
            ok[ok] = nodes[r[ok] + dy, c[ok]] & nodes[r[ok], c[ok] + dx]
        a, b = idx[r[ok], c[ok]], idx[r2[ok], c2[ok]]
        step = cell * math.hypot(dy, dx)
        src += [a, b]
        dst += [b, a]
        wt += [np.full(len(a), step)] * 2
    # a super source with an edge of (initial length + 1) to every seed (no zero weights)
    seed_nodes = idx[start]
    src.append(np.full(len(seed_nodes), n))
    dst.append(seed_nodes)
    wt.append(seeds[start] + 1.0)
    g = coo_matrix((np.concatenate(wt), (np.concatenate(src), np.concatenate(dst))), shape=(n + 1, n + 1)).tocsr()
    d = dijkstra(g, directed=True, indices=n) - 1.0
    out = np.full(nodes.shape, np.inf)
    out[nodes] = d[:n]
    return out


def dijkstra_from(domain: np.ndarray, sources: np.ndarray, cell: float = C) -> np.ndarray:
    return dijkstra8(domain, np.where(sources, 0.0, np.inf), cell)


def fmm_domain(td: TopDownMaps, sources: np.ndarray) -> np.ndarray:
    """The FMM domain of distance_map: traversable, the corner bridges between traversable
    cells (tested on their own below), the sources, and free floor within the agent's
    radius plus a cell of a source (measured between cell centres)."""
    near = ndimage.distance_transform_edt(~sources) <= CFG.agent_radius_cells + 1.0
    bridges = corner_bridges(td.traversable, td.free)
    return td.traversable | bridges | sources | (td.free & near)


def assert_like_dijkstra(fmm: np.ndarray, dij: np.ndarray, where: np.ndarray, what: str = "") -> None:
    far = where & np.isfinite(dij) & (dij > 1.0)
    assert far.sum() > 100, f"{what}: too few cells to compare"
    f, d = fmm[far].astype(float), dij[far]
    # The FMM starts from the interpolated zero contour, which lies between source cells
    # and their neighbours: half a cell nearer than the source centres Dijkstra starts from
    # on axis-aligned target edges, up to a cell on the jagged edges of rotated targets.
    low = d / OCTILE - C - 0.005
    high = 1.05 * d
    assert np.all(f >= low), f"{what}: FMM {f[f < low][:5]} shorter than Dijkstra allows {low[f < low][:5]}"
    assert np.all(f <= high), f"{what}: FMM {f[f > high][:5]} longer than Dijkstra {d[f > high][:5]}"
    # 8-neighbour paths average ~5.5 % long over all directions: the FMM is typically that
    # much shorter, never typically longer
    ratio = np.median(f / d)
    assert 1 / OCTILE - 0.01 <= ratio <= 1.0, f"{what}: median FMM / Dijkstra {ratio:.3f}"


def assert_sane(dist: np.ndarray) -> None:
    assert dist.dtype == np.float32
    assert not np.isnan(dist).any()
    assert (dist >= 0).all()


def maps_from(floor: np.ndarray, obstacle: np.ndarray) -> TopDownMaps:
    """TopDownMaps of hand-drawn floor and obstacle arrays (no scene needed)."""
    trav, islands = traversable_from(floor, obstacle, CFG.agent_radius_cells)
    shape = floor.shape
    return TopDownMaps(
        GridSpec((0.0, 0.0), shape, C), floor, obstacle, trav, islands,
        np.zeros((NUM_SEMANTIC, *shape), bool), np.full(shape, -1, np.int16), np.full(shape, -1, np.int16),
        CFG.agent_radius_cells,
    )


def grid_for(width: float, depth: float, margin: float = 0.5) -> GridSpec:
    return GridSpec((-margin, -margin), (int(round((depth + 2 * margin) / C)), int(round((width + 2 * margin) / C))), C)


def test_octile_factor():
    assert OCTILE == pytest.approx(1.0824, abs=1e-4)


def test_reference_dijkstra_on_a_line_and_diagonal():
    dom = np.ones((5, 9), bool)
    src = np.zeros_like(dom)
    src[2, 0] = True
    d = dijkstra_from(dom, src, 1.0)
    np.testing.assert_allclose(d[2], np.arange(9))
    assert d[0, 2] == pytest.approx(2 * math.sqrt(2))
    assert d[0, 4] == pytest.approx(2 * math.sqrt(2) + 2)


# --------------------------------------------------------------------------- fmm_distance on drawn domains


def test_fmm_open_floor_is_the_distance_to_the_source_edge():
    h, w = 81, 101
    dom = np.ones((h, w), bool)
    src = np.zeros_like(dom)
    src[35:46, 45:56] = True
    f = fmm_distance(src, dom, C)
    assert_sane(f)
    rr, cc = np.mgrid[:h, :w]
    x, y = (cc + 0.5) * C, (rr + 0.5) * C
    dx = np.maximum(np.maximum(45 * C - x, x - 56 * C), 0)
    dy = np.maximum(np.maximum(35 * C - y, y - 46 * C), 0)
    exact = np.hypot(dx, dy)  # from cell centres to the source block's outer edge
    assert (f[src] == 0).all()
    assert np.abs(f - exact)[~src].max() < 0.02
    assert_like_dijkstra(f, dijkstra_from(dom, src), dom, "open floor")


def test_fmm_l_shaped_corridor():
    dom = np.zeros((80, 80), bool)
    dom[0:10, :] = True  # horizontal arm, 0.5 m wide
    dom[:, 70:80] = True  # vertical arm
    src = np.zeros_like(dom)
    src[0:10, 0:2] = True  # the far end of the horizontal arm
    f = fmm_distance(src, dom, C)
    assert_sane(f)
    assert np.isinf(f[~dom]).all() and np.isfinite(f[dom]).all()
    assert_like_dijkstra(f, dijkstra_from(dom, src), dom, "L corridor")
    # the exact geodesic to the top of the vertical arm turns at the inner corner (3.5, 0.5)
    p = np.array([75.5, 75.5]) * C
    corner = np.array([3.5, 0.5])
    exact = np.linalg.norm(p - corner) + (corner[0] - 2 * C)
    assert f[75, 75] == pytest.approx(exact, rel=0.02)
    # monotone along the path: the far end of the vertical arm is the farthest cell
    assert f[79, 75] == pytest.approx(f[dom].max(), abs=0.1)


def test_fmm_room_with_a_wall_and_a_door_gap():
    dom = np.ones((60, 80), bool)
    dom[:, 39:41] = False  # a wall across the room ...
    dom[25:35, 39:41] = True  # ... with a 0.5 m gap
    src = np.zeros_like(dom)
    src[5:8, 5:8] = True
    f = fmm_distance(src, dom, C)
    assert_sane(f)
    assert np.isinf(f[~dom]).all()
    assert_like_dijkstra(f, dijkstra_from(dom, src), dom, "wall with gap")
    # right behind the wall: the way is through the gap, not straight. The front moves
    # between domain cell centres, so it turns at the centres of the cells beside the gap's
    # lower end, (38, 25) and (41, 25), and it starts at the source block's corner (8, 8).
    straight = math.hypot((41.5 - 8) * C, (5.5 - 8) * C)
    via_gap = math.hypot((38.5 - 8) * C, (25.5 - 8) * C) + 3 * C + (25.5 - 5.5) * C
    assert f[5, 41] > straight + 0.5
    assert f[5, 41] == pytest.approx(via_gap, rel=0.01)


def test_fmm_walks_around_an_obstacle():
    dom = np.ones((60, 100), bool)
    dom[10:50, 45:55] = False  # a 2 m long block in the way
    src = np.zeros_like(dom)
    src[30, 10] = True
    f = fmm_distance(src, dom, C)
    assert_like_dijkstra(f, dijkstra_from(dom, src), dom, "around a block")
    # straight through would be 4 m; around, the path turns at the centres of the cells
    # beside the block's corners, (44, 9) and (55, 9), and starts half a cell out
    behind = f[30, 90]
    leg = math.hypot(44 - 10, 30 - 9) * C
    around = leg + 11 * C + leg - C / 2
    assert behind > 4.0 * 1.1
    assert behind == pytest.approx(around, rel=0.01)


def test_fmm_zero_and_inf_rules():
    dom = np.zeros((40, 60), bool)
    dom[5:20, 5:30] = True  # piece with the source
    dom[25:35, 40:55] = True  # a separate piece, no source
    src = np.zeros_like(dom)
    src[10, 10] = True
    src[38, 2] = True  # a source cell outside the domain counts as its own domain
    f = fmm_distance(src, dom, C)
    assert_sane(f)
    assert (f[src] == 0).all() and (f[~src] > 0).all()
    assert np.isinf(f[25:35, 40:55]).all()
    assert np.isinf(f[~(dom | src)]).all()
    assert np.isfinite(f[5:20, 5:30]).all()
    # no sources: all infinite
    assert np.isinf(fmm_distance(np.zeros_like(dom), dom, C)).all()
    # a source-only domain: zero there, inf elsewhere
    f = fmm_distance(src, np.zeros_like(dom), C)
    assert (f[src] == 0).all() and np.isinf(f[~src]).all()
    # the cell size scales the distances
    f1 = fmm_distance(src, dom, 1.0)
    f2 = fmm_distance(src, dom, 0.1)
    fin = np.isfinite(f1)
    np.testing.assert_allclose(f2[fin], 0.1 * f1[fin], rtol=1e-5)


def test_distance_is_finite_on_the_whole_traversable_piece_through_a_diagonal_pinch():
    """Two offset wall stubs leave a passage whose traversable cells touch only diagonally.
    traversable_from keeps it as one 8-connected piece (the agent's centre can pass: the
    stubs' corners are 0.4 m apart, the agent is 0.36 m wide), so every traversable cell is
    connected to the target and must get a finite distance, as 8-neighbour Dijkstra does."""
    floor = np.zeros((50, 50), bool)
    floor[2:-2, 2:-2] = True
    obstacle = np.zeros_like(floor)
    obstacle[24:27, :20] = True
    obstacle[27:30, 28:] = True
    td = maps_from(floor, obstacle)
    assert td.island_cells == 0
    _, n8 = ndimage.label(td.traversable, structure=np.ones((3, 3)))
    assert n8 == 1
    src = np.zeros_like(floor)
    src[8, 25] = True
    dist = distance_map(src, td)
    assert_sane(dist)
    dij = dijkstra_from(fmm_domain(td, src), src)
    assert np.isfinite(dij[td.traversable]).all()
    unreached = int(np.isinf(dist[td.traversable]).sum())
    assert unreached == 0, f"{unreached} of {int(td.traversable.sum())} traversable cells are inf"


# --------------------------------------------------------------------------- relax_into


def test_relax_into_equals_shortest_paths_around_a_wall_end():
    n = 12
    dist = np.full((n, n), np.inf, np.float32)
    dist[:, :3] = np.linspace(0.0, 0.3, n)[:, None]  # finite values on the left
    region = np.zeros((n, n), bool)
    region[:, 4:] = True
    region[n - 2 :, 3] = True  # the wall (column 3) ends two cells from the bottom
    out = relax_into(dist, region, steps=100, cell_size_m=C)
    ref = dijkstra8(region, dist, C)
    np.testing.assert_allclose(out[region], ref[region], rtol=1e-5)
    np.testing.assert_array_equal(out[~region], dist[~region])  # other cells untouched
    # right behind the wall's top, the value is the path around its end, not straight across
    assert out[0, 4] > dist[0, 2] + 2 * C + 0.3


def test_relax_into_stops_after_its_steps():
    dist = np.full((1, 20), np.inf, np.float32)
    dist[0, 0] = 0.0
    region = np.ones((1, 20), bool)
    region[0, 0] = False
    out = relax_into(dist, region, steps=5, cell_size_m=C)
    np.testing.assert_allclose(out[0, :6], C * np.arange(6), rtol=1e-6)
    assert np.isinf(out[0, 6:]).all()
    np.testing.assert_array_equal(relax_into(dist, region, steps=0, cell_size_m=C), dist)
    np.testing.assert_array_equal(relax_into(dist, np.zeros_like(region), steps=5, cell_size_m=C), dist)


def test_relax_into_does_not_cross_an_axis_aligned_thin_wall():
    dist = np.full((10, 10), np.inf, np.float32)
    dist[:, :4] = 0.0
    region = np.zeros((10, 10), bool)
    region[:, 5:] = True  # column 4 is the wall, it spans the whole map
    out = relax_into(dist, region, steps=10, cell_size_m=C)
    assert np.isinf(out[:, 4:]).all()


def test_relax_into_does_not_cross_a_diagonal_thin_wall():
    """A one-cell diagonal wall is 8-connected: a diagonal step between two of its cells
    passes through the wall's corner point. Values must not jump through it."""
    n = 10
    wall = np.eye(n, dtype=bool)
    below = np.tril(np.ones((n, n), bool), -1)
    above = np.triu(np.ones((n, n), bool), 1)
    dist = np.full((n, n), np.inf, np.float32)
    dist[below] = 0.0
    out = relax_into(dist, above, steps=5, cell_size_m=C)
    assert not wall[above].any()
    leaked = int(np.isfinite(out[above]).sum())
    assert leaked == 0, f"{leaked} cells behind the wall got finite values, e.g. {out[0, 1]} at (0, 1)"


# --------------------------------------------------------------------------- distance_map on hand-built scenes


def _room_with_door(scene_kit, door: bool = True):
    """6 x 3 m, outer walls, an inner wall at x ~ 3 with a 1 m door (y in [1, 2]); a chair in
    the left room, a couch and an unlabelled table in the right one."""
    kit = scene_kit()
    t = 0.1
    kit.floor(0.0, 0.0, 6.0, 3.0)
    for box in ((0, 0, 6, t), (0, 3 - t, 6, 3), (0, 0, t, 3), (6 - t, 0, 6, 3)):
        kit.wall(*box)
    if door:
        kit.wall(2.963, 0.0, 3.063, 1.013)
        kit.wall(2.963, 2.013, 3.063, 3.0)
    else:
        kit.wall(3.963, 0.0, 4.063, 3.0)
    chair = kit.obj("chair", (0.713, 0.713), (0.45, 0.5, 0.9))
    couch = kit.obj("couch", (5.313, 1.513), (0.8, 1.8, 0.8), yaw=0.0)
    kit.obj(None, (4.213, 2.213), (0.8, 0.6, 0.75), kind="table")
    return kit.build(), chair, couch


def _check_rules(td, dist, sources):
    assert_sane(dist)
    assert (dist[sources] == 0).all()
    assert (dist[~sources] > 0).all()
    assert np.isinf(dist[td.obstacle & ~sources]).all(), "an obstacle other than the target is finite"
    assert np.isinf(dist[~td.floor & ~sources]).all(), "off the floor is finite"
    domain = fmm_domain(td, sources)
    # relaxed cells: free, outside the domain, within the relaxation's reach of it, and
    # never lower than a neighbour's value plus the step to it (no jumps)
    relaxed = np.isfinite(dist) & ~domain
    assert (relaxed <= td.free).all()
    # exactly the free cells a few 8-neighbour steps (the radius in cells, rounded up, plus
    # one) through free floor from the reached part of the domain are finite
    region = td.free & ~domain
    reach = np.isfinite(dist) & domain
    for _ in range(int(math.ceil(CFG.agent_radius_cells)) + 1):
        reach |= ndimage.binary_dilation(reach, np.ones((3, 3))) & region
    np.testing.assert_array_equal(relaxed, reach & region)
    if relaxed.any():
        pad = np.pad(dist.astype(float), 1, constant_values=np.inf)
        r, c = np.nonzero(relaxed)
        best = np.full(len(r), np.inf)
        for dy in (-1, 0, 1):
            for dx in (-1, 0, 1):
                if dy or dx:
                    best = np.minimum(best, pad[r + 1 + dy, c + 1 + dx] + C * math.hypot(dy, dx))
        assert (dist[r, c] >= best - 1e-5).all()
    return domain


def test_distance_map_room_with_door_matches_dijkstra(scene_kit):
    scene, chair, couch = _room_with_door(scene_kit, door=True)
    g = grid_for(6.0, 3.0)
    td = compute_topdown(scene, grid=g)
    for category in ("chair", "couch"):
        src = target_sources(scene, td, category)
        assert src.any()
        dist = distance_map(src, td)
        domain = _check_rules(td, dist, src)
        assert np.isfinite(dist[td.traversable]).all()
        assert_like_dijkstra(dist, dijkstra_from(domain, src), domain, category)
    # right behind the inner wall, the path goes up through the door (y in [1, 2]) and back
    d = distance_map(target_sources(scene, td, "chair"), td)
    r, c = g.cell_index(np.array([3.35, 0.45]))
    assert td.traversable[r, c]
    straight = math.hypot(3.35 - 0.938, 0.463 - 0.45)  # to the chair's right edge
    assert straight + 0.5 < d[r, c] < straight + 1.5


def test_target_in_a_closed_room(scene_kit):
    scene, chair, couch = _room_with_door(scene_kit, door=False)
    g = grid_for(6.0, 3.0)
    td = compute_topdown(scene, grid=g)
    X = g.cell_center_m(*np.indices(g.shape))[..., 0]
    left, right = X < 3.963, X > 4.063
    assert td.traversable[left].any() and not td.traversable[right].any()
    src = target_sources(scene, td, "chair")
    dist = distance_map(src, td)
    _check_rules(td, dist, src)
    assert np.isfinite(dist[td.traversable]).all()
    assert np.isinf(dist[right]).all(), "cells outside the closed room are finite"
    # the couch stands in the cut-off room: nothing on the main piece reaches it
    d_couch = distance_map(target_sources(scene, td, "couch"), td)
    assert_sane(d_couch)
    assert np.isinf(d_couch[left]).all()
    # the cheap reachability test agrees with the distance field
    assert is_reachable(src, td)
    assert not is_reachable(target_sources(scene, td, "couch"), td)
    assert not is_reachable(np.zeros_like(src), td)


def test_absent_category_is_inf_everywhere(scene_kit):
    scene, chair, couch = _room_with_door(scene_kit)
    td = compute_topdown(scene, grid=grid_for(6.0, 3.0))
    maps = target_distance_maps(scene, td)
    assert maps.shape == (len(TARGET_CATEGORIES), *td.grid.shape) and maps.dtype == np.float32
    for k, name in enumerate(TARGET_CATEGORIES):
        assert not np.isnan(maps[k]).any() and (maps[k] >= 0).all()
        if name in ("chair", "couch"):
            assert np.isfinite(maps[k][td.traversable]).all()
        else:
            assert np.isinf(maps[k]).all(), name
    sub = target_distance_maps(scene, td, categories=("couch",))
    np.testing.assert_array_equal(sub[0], maps[target_index("couch")])
    assert np.isinf(distance_map(np.zeros(td.grid.shape, bool), td)).all()


def _tv_on_stand(scene_kit, supported: bool = True, chain: bool = False, cycle: bool = False):
    kit = scene_kit()
    kit.floor(0.0, 0.0, 4.0, 3.0)
    if chain:  # a low platform (below the band) under the stand
        base = kit.obj(None, (2.013, 1.513), (1.8, 0.8, 0.1), kind="platform")
        stand = kit.obj(None, (2.013, 1.513), (1.2, 0.45, 0.5), z0=0.1, support=base, kind="tv_stand")
        kit.obj("tv", (2.013, 1.513), (0.8, 0.08, 0.5), z0=0.6, support=stand)
    else:
        stand = kit.obj(None, (2.013, 1.513), (1.2, 0.45, 0.5), kind="tv_stand", support=1 if cycle else None)
        kit.obj("tv", (2.013, 1.513), (0.8, 0.08, 0.5), z0=0.5, support=stand if supported else None)
    return kit.build()


def test_target_on_a_support_is_zero_on_the_support(scene_kit):
    g = grid_for(4.0, 3.0)
    scene = _tv_on_stand(scene_kit)
    td = compute_topdown(scene, grid=g)
    stand = object_footprint(scene, 0, g)
    tv = td.semantic[5]
    assert (stand & ~tv).sum() > 50  # the stand reaches well beyond the tv
    dist = distance_map(target_sources(scene, td, "tv"), td)
    assert (dist[stand] == 0).all()
    assert (dist[tv] == 0).all()
    _check_rules(td, dist, stand | tv)
    # the end of the stand, 0.3 m from the tv: zero; a cell just beyond it: a few cm
    r, c = g.cell_index(np.array([2.013 + 0.58, 1.513]))
    assert dist[r, c] == 0
    r, c = g.cell_index(np.array([2.013 + 0.65, 1.513]))
    assert 0 < dist[r, c] <= 0.1
    # without the support relation, the stand is just another obstacle
    scene2 = _tv_on_stand(scene_kit, supported=False)
    td2 = compute_topdown(scene2, grid=g)
    d2 = distance_map(target_sources(scene2, td2, "tv"), td2)
    r, c = g.cell_index(np.array([2.013 + 0.58, 1.513]))
    assert np.isinf(d2[r, c])


def test_support_chain_and_cycle(scene_kit):
    g = grid_for(4.0, 3.0)
    scene = _tv_on_stand(scene_kit, chain=True)
    td = compute_topdown(scene, grid=g)
    src = target_sources(scene, td, "tv")
    for oid in (0, 1, 2):
        assert src[object_footprint(scene, oid, g)].all()
    dist = distance_map(src, td)
    base = object_footprint(scene, 0, g)
    assert (dist[base] == 0).all()
    # a support cycle terminates and still covers both objects
    scene = _tv_on_stand(scene_kit, cycle=True)
    td = compute_topdown(scene, grid=g)
    src = target_sources(scene, td, "tv")
    assert src[object_footprint(scene, 0, g)].all() and src[object_footprint(scene, 1, g)].all()


def test_front_leaves_a_target_the_agent_cannot_stand_next_to(scene_kit):
    """A chair against the wall between two cabinets, with 0.2 m gaps either side: the
    agent's centre can't enter the gaps, yet the distance is finite there and small."""
    kit = scene_kit()
    kit.floor(0.0, 0.0, 4.0, 3.0)
    kit.wall(0.0, 0.0, 4.0, 0.1)
    kit.obj("chair", (2.013, 0.363), (0.4, 0.5, 0.9))
    kit.obj(None, (1.213, 0.413), (0.8, 0.6, 0.9), kind="cabinet")  # right edge at 1.613, gap 0.2 m
    kit.obj(None, (2.813, 0.413), (0.8, 0.6, 0.9), kind="cabinet")  # left edge at 2.413
    g = grid_for(4.0, 3.0)
    scene = kit.build()
    td = compute_topdown(scene, grid=g)
    src = target_sources(scene, td, "chair")
    dist = distance_map(src, td)
    _check_rules(td, dist, src)
    gap = np.zeros(g.shape, bool)
    xy = g.cell_center_m(*np.indices(g.shape))
    gap[(xy[..., 0] > 1.65) & (xy[..., 0] < 1.78) & (xy[..., 1] > 0.2) & (xy[..., 1] < 0.6)] = True
    assert (gap & td.free).sum() > 5 and not (gap & td.traversable).any()
    assert np.isfinite(dist[gap & td.free]).all()
    assert dist[gap & td.free].max() < 0.35
    assert np.isfinite(dist[td.traversable]).all()


def test_distance_map_does_not_leak_through_a_thin_diagonal_wall(scene_kit):
    """A single-sided wall (one vertical quad, as in a scan) at 45 deg cuts the floor in two;
    the target is on the larger side. No cell on the other side can reach it."""
    kit = scene_kit()
    kit.floor(0.0, 0.0, 6.0, 4.0)
    p0, p1 = np.array([1.51, -0.5]), np.array([6.51, 4.5])
    kit.raw([[*p0, 0.0], [*p1, 0.0], [*p1, 2.5], [*p0, 2.5]], [[0, 1, 2], [0, 2, 3]], LABEL_WALL)
    kit.obj("chair", (0.8, 3.0), (0.4, 0.4, 0.8))
    g = grid_for(6.0, 4.0)
    scene = kit.build()
    td = compute_topdown(scene, grid=g)
    dist = distance_map(target_sources(scene, td, "chair"), td)
    assert_sane(dist)
    xy = g.cell_center_m(*np.indices(g.shape))
    u = (p1 - p0) / np.linalg.norm(p1 - p0)
    side = u[0] * (xy[..., 1] - p0[1]) - u[1] * (xy[..., 0] - p0[0])  # > 0: the chair's side
    behind = td.free & (side < -0.1)  # more than two cells behind the wall
    assert behind.sum() > 1000 and td.island_cells > 1000
    assert np.isfinite(dist[td.traversable]).all()
    leaked = int(np.isfinite(dist[behind]).sum())
    assert leaked == 0, f"{leaked} free cells behind the wall have finite distances, up to {dist[behind][np.isfinite(dist[behind])].max():.2f} m"


# --------------------------------------------------------------------------- procedural houses


@pytest.fixture(scope="module", params=[0, 1])
def house_maps(request):
    scene, td = generate_house_with_topdown(request.param)
    return scene, td, target_distance_maps(scene, td)


def test_house_distance_maps_match_dijkstra(house_maps):
    scene, td, maps = house_maps
    present = [c for c in TARGET_CATEGORIES if scene.objects_of(c)]
    assert len(present) >= 3
    for k, category in enumerate(TARGET_CATEGORIES):
        dist = maps[k]
        src = target_sources(scene, td, category)
        if category not in present:
            assert not src.any() and np.isinf(dist).all()
            continue
        domain = _check_rules(td, dist, src)
        dij = dijkstra_from(domain, src)
        # the same cells are reached, and every traversable cell is (one piece, targets reachable)
        np.testing.assert_array_equal(np.isfinite(dist[domain]), np.isfinite(dij[domain]))
        assert np.isfinite(dist[td.traversable]).all(), category
        assert_like_dijkstra(dist, dij, domain, f"seed {scene.meta['seed']} {category}")


def test_house_targets_and_their_supports_are_zero(house_maps):
    scene, td, maps = house_maps
    checked = 0
    for obj in scene.objects:
        if obj.category not in TARGET_CATEGORIES:
            continue
        dist = maps[target_index(obj.category)]
        assert (dist[object_footprint(scene, obj.object_id, td.grid)] == 0).all()
        sid = obj.support_id
        while sid is not None:
            assert (dist[object_footprint(scene, sid, td.grid)] == 0).all(), (obj.kind, scene.objects[sid].kind)
            checked += 1
            sid = scene.objects[sid].support_id
    if scene.meta["seed"] == 0:
        assert checked > 0  # house 0 has targets standing on furniture


def test_corner_bridges_join_diagonal_neighbours_only():
    m = np.zeros((4, 4), bool)
    m[0, 0] = m[1, 1] = True  # touch at a corner only
    m[2, 3] = m[3, 2] = True  # the other diagonal
    allowed = np.ones_like(m)
    allowed[0, 1] = False  # the first side cell is blocked: the bridge takes the other one
    b = corner_bridges(m, allowed)
    assert b[1, 0] and not b[0, 1]
    assert b[2, 2] or b[3, 3]
    assert b.sum() == 2
    m[0, 1] = True  # already joined through a side cell: no bridge needed
    assert not corner_bridges(m, allowed)[1, 0]

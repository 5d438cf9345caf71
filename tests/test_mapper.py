"""The semantic mapper (datagen/explore/mapper.py): depth + semantics + pose -> 17-channel map.

Hand-built scenes (the `scene_kit` fixture) check that a box lands in the right cells;
procedural houses check the map against the top-down ground truth after a scripted walk;
synthetic frames check the local window's bookkeeping. Expected cells are computed from
world coordinates with plain arithmetic (floor(x / 5 cm) relative to the start cell), not
with the mapper's own GridSpec, so that the lattice placement itself is tested.
"""

from __future__ import annotations

import math

import numpy as np
import pytest
from scipy import ndimage

from datagen.explore.mapper import EXPLORED, OBSTACLE, MapperConfig, SemanticMapper
from datagen.world.camera import Pose, depth_to_points
from datagen.world.categories import (
    NUM_MAP_CHANNELS,
    NUM_SEMANTIC,
    SEMANTIC_CATEGORIES,
    semantic_index,
)
from datagen.world.houses import generate_house_with_topdown
from datagen.world.simulator import MOVE_FORWARD, TURN_LEFT, TURN_RIGHT, SimConfig, Simulator
from datagen.world.topdown import compute_topdown, face_triangles, rasterize_triangles

C = 0.05  # cell size (m)
N_GLOBAL, N_LOCAL = 480, 240
CHAIR = semantic_index("chair")
K3 = np.ones((3, 3), bool)  # one-cell tolerance (8-neighbourhood)


def expected_cell(start: Pose, x: float, y: float) -> tuple[int, int]:
    """(row, col) of the global-map cell holding world (x, y): the start's cell is (240, 240)."""
    return (math.floor(y / C) - math.floor(start.y_m / C) + N_GLOBAL // 2,
            math.floor(x / C) - math.floor(start.x_m / C) + N_GLOBAL // 2)


def cell_centres_world(mapper: SemanticMapper) -> tuple[np.ndarray, np.ndarray]:
    rows, cols = np.indices((N_GLOBAL, N_GLOBAL))
    xy = mapper.grid.cell_center_m(rows, cols)
    return xy[..., 0], xy[..., 1]


def rect_signed(X, Y, x0, y0, x1, y1):
    """Signed distance of points to an axis-aligned rectangle (< 0 inside)."""
    qx = np.maximum(x0 - X, X - x1)
    qy = np.maximum(y0 - Y, Y - y1)
    return np.hypot(np.maximum(qx, 0), np.maximum(qy, 0)) + np.minimum(np.maximum(qx, qy), 0)


def map_scene(kit, poses, config: SimConfig | None = None) -> tuple[SemanticMapper, list]:
    scene = kit.build()
    sim = Simulator(scene, compute_topdown(scene), config or SimConfig())
    mapper = SemanticMapper()
    mapper.reset(poses[0])
    frames = []
    for p in poses:
        obs = sim.reset(p)
        mapper.update(obs.depth_m, obs.semantic, obs.pose)
        frames.append(obs)
    return mapper, frames


# -- (1) a box placed by hand -------------------------------------------------------------
BOX = (1.813, -0.187, 2.213, 0.213)  # x0, y0, x1, y1 of a 0.4 x 0.4 x 0.8 m chair, off the lattice
VIEWS = {
    # pose, the face it sees ("x" = the face x = x0 seen from -x, "y" = the face y = y0 from -y)
    "from -x": (Pose(0.0, 0.0, 0.0), "x"),
    "from -y": (Pose(2.013, -2.0, 90.0), "y"),
    "oblique": (Pose(3.913, 1.913, 225.0), None),
}


def chair_kit(kit_factory):
    kit = kit_factory()
    kit.floor(-1.0, -3.0, 5.0, 3.0)
    x0, y0, x1, y1 = BOX
    kit.obj("chair", ((x0 + x1) / 2, (y0 + y1) / 2), (0.4, 0.4, 0.8))
    return kit


@pytest.mark.parametrize("view", list(VIEWS))
def test_a_chair_lands_in_the_right_cells(scene_kit, view):
    pose, face = VIEWS[view]
    mapper, _ = map_scene(chair_kit(scene_kit), [pose])
    g = mapper.global_map
    assert g.shape == (NUM_MAP_CHANNELS, N_GLOBAL, N_GLOBAL) and g.dtype == bool
    assert mapper.agent_cell(pose) == (N_GLOBAL // 2, N_GLOBAL // 2)
    X, Y = cell_centres_world(mapper)
    # the mapper's cell centres are where plain lattice arithmetic puts them
    r, c = expected_cell(pose, BOX[0] + 0.001, BOX[1] + 0.001)
    assert X[r, c] == pytest.approx(math.floor((BOX[0] + 0.001) / C) * C + C / 2)
    assert Y[r, c] == pytest.approx(math.floor((BOX[1] + 0.001) / C) * C + C / 2)
    sd = rect_signed(X, Y, *BOX)
    obst, chair = g[OBSTACLE], g[2 + CHAIR]
    assert obst.sum() > 8, f"only {obst.sum()} obstacle cells"
    # every obstacle / chair cell is within one cell of the chair's footprint
    assert sd[obst].max() <= C, f"obstacle cell {sd[obst].max():.3f} m outside the chair"
    # the only thing in the band is the chair: the obstacle and chair channels agree
    np.testing.assert_array_equal(obst, chair)
    others = [k for k in range(NUM_SEMANTIC) if k != CHAIR and g[2 + k].any()]
    assert not others, f"channels of {[SEMANTIC_CATEGORIES[k] for k in others]} are marked"
    if face is not None:
        # the whole face the agent sees is marked, each cell within one cell of where it belongs
        x0, y0, x1, y1 = BOX
        if face == "x":
            ys = np.arange(y0 + C, y1 - C + 1e-9, 0.01)
            cells = [expected_cell(pose, x0 + 0.001, y) for y in ys]
            near = [any(obst[r, c + d] for d in (-1, 0, 1)) for r, c in cells]
        else:
            xs = np.arange(x0 + C, x1 - C + 1e-9, 0.01)
            cells = [expected_cell(pose, x, y0 + 0.001) for x in xs]
            near = [any(obst[r + d, c] for d in (-1, 0, 1)) for r, c in cells]
        assert all(near), f"face cells not marked: {[cl for cl, ok in zip(cells, near) if not ok]}"
    # the floor between the agent's nearest visible floor (1.43 m) and the chair: explored, free
    h = pose.heading_rad
    fwd = (X - pose.x_m) * math.cos(h) + (Y - pose.y_m) * math.sin(h)
    lat = -(X - pose.x_m) * math.sin(h) + (Y - pose.y_m) * math.cos(h)
    near_floor = (fwd >= 1.5) & (fwd <= 1.7) & (np.abs(lat) <= 0.15) & (sd > C)
    assert near_floor.sum() >= 10
    assert g[EXPLORED][near_floor].all() and not obst[near_floor].any()
    side_floor = (fwd >= 2.5) & (fwd <= 3.5) & (np.abs(lat) >= 0.8) & (np.abs(lat) <= 1.2) & (sd > C)
    side_floor &= (X > -0.9) & (X < 4.9) & (Y > -2.9) & (Y < 2.9)  # on the floor slab
    assert side_floor.sum() >= 50
    assert g[EXPLORED][side_floor].all() and not obst[side_floor].any()
    # behind the agent nothing is explored
    assert not g[EXPLORED][fwd < -0.5].any()


def test_the_full_resolution_frame_maps_the_same_cells(scene_kit):
    pose = VIEWS["from -x"][0]
    kit = chair_kit(scene_kit)
    sub, _ = map_scene(kit, [pose])
    scene = kit.build()
    sim = Simulator(scene, compute_topdown(scene))
    sim.reset(pose)
    full = sim.observe(full_resolution=True)
    mapper = SemanticMapper()
    mapper.reset(pose)
    mapper.update(full.depth_m, full.semantic, full.pose)
    a, b = sub.global_map[OBSTACLE], mapper.global_map[OBSTACLE]
    assert a.sum() > 8
    # the full frame holds the subsample's rays: a superset of its cells (more of the chair's
    # top is sampled), all of them still within one cell of the chair
    assert (a & ~b).sum() == 0 and b.sum() > a.sum()
    X, Y = cell_centres_world(mapper)
    assert rect_signed(X, Y, *BOX)[b].max() <= C
    np.testing.assert_array_equal(b, mapper.global_map[2 + CHAIR])


@pytest.mark.parametrize("z0, z1, what", [(0.0, 0.2, "low"), (1.0, 1.4, "high")])
def test_objects_outside_the_height_band_are_not_obstacles(scene_kit, z0, z1, what):
    kit = scene_kit()
    kit.floor(-1.0, -3.0, 5.0, 3.0)
    x0, y0, x1, y1 = BOX
    kit.obj("chair", ((x0 + x1) / 2, (y0 + y1) / 2), (0.4, 0.4, z1 - z0), z0=z0)
    pose = Pose(0.0, 0.0, 0.0)
    mapper, frames = map_scene(kit, [pose])
    assert (frames[0].semantic == CHAIR).sum() > 20, f"the {what} box is not in view"
    g = mapper.global_map
    assert not g[OBSTACLE].any(), f"a box between {z0} and {z1} m became an obstacle"
    assert not g[2 + CHAIR].any(), f"a box between {z0} and {z1} m marked the chair channel"
    # ... but where it was seen is explored
    X, Y = cell_centres_world(mapper)
    sd = rect_signed(X, Y, *BOX)
    assert g[EXPLORED][sd < -C].sum() >= 4


# -- (2) a scripted walk in procedural houses ---------------------------------------------
WALK = ([TURN_LEFT] * 12 + [MOVE_FORWARD] * 6 + [TURN_LEFT] * 15 + [MOVE_FORWARD] * 6 + [TURN_RIGHT] * 12)


def tolerant_iou(pred: np.ndarray, gt: np.ndarray) -> float:
    """IoU with one cell of tolerance: intersection = GT cells within one cell (8-neighbour)
    of a predicted cell; union = all GT cells + predicted cells more than a cell from any GT
    cell. With no tolerance this is the plain IoU |G & P| / |G | P|."""
    hit = gt & ndimage.binary_dilation(pred, K3)
    extra = pred & ~ndimage.binary_dilation(gt, K3)
    union = int(gt.sum() + extra.sum())
    return 1.0 if union == 0 else float(hit.sum()) / union


def paste(global_shape, dr: int, dc: int, arr: np.ndarray) -> np.ndarray:
    """A top-down array placed in the global map frame (cell (r, c) -> (r + dr, c + dc));
    what falls outside the global map is dropped."""
    out = np.zeros(global_shape, dtype=arr.dtype)
    h, w = arr.shape
    r0, c0 = max(dr, 0), max(dc, 0)
    r1, c1 = min(dr + h, global_shape[0]), min(dc + w, global_shape[1])
    if r1 > r0 and c1 > c0:
        out[r0:r1, c0:c1] = arr[r0 - dr : r1 - dr, c0 - dc : c1 - dc]
    return out


def walk_house(seed: int):
    scene, td = generate_house_with_topdown(seed)
    sim = Simulator(scene, td, SimConfig())
    # start on the most open traversable cell, facing +x
    dist = ndimage.distance_transform_edt(td.traversable)
    r, c = np.unravel_index(np.argmax(dist), dist.shape)
    x, y = td.grid.cell_center_m(r, c)
    obs = sim.reset(Pose(float(x), float(y), 0.0))
    mapper = SemanticMapper()
    mapper.reset(obs.pose)
    cfg = mapper.config
    seen_low = np.zeros((N_GLOBAL, N_GLOBAL), bool)
    for action in [None, *WALK]:
        if action is not None:
            obs = sim.step(action)
        mapper.update(obs.depth_m, obs.semantic, obs.pose)
        # where this frame showed the world at or below the band's top (floor, obstacles)
        valid = (obs.depth_m >= cfg.camera.min_depth_m) & (obs.depth_m <= cfg.camera.max_depth_m)
        pts = depth_to_points(obs.depth_m, obs.pose, cfg.camera, cfg.camera.map_stride)[valid]
        pts = pts[pts[:, 2] <= cfg.obstacle_max_height_m]
        rr, cc = mapper.grid.cell_index(pts[:, :2])
        ok = (rr >= 0) & (rr < N_GLOBAL) & (cc >= 0) & (cc < N_GLOBAL)
        seen_low[rr[ok], cc[ok]] = True
    return scene, td, mapper, seen_low


@pytest.mark.parametrize("seed", [2, 9, 14])
def test_mapped_house_agrees_with_the_topdown_ground_truth(seed):
    """After a 51-step walk (a turn in place, 6 steps forward, a turn and a half, 6 steps,
    a turn back; the simulator's "stop" collisions), the map is compared with the top-down
    ground truth as follows.

    Frames: the GT grid and the global map are lattice-aligned, so GT cell (r, c) is global
    cell (r + dr, c + dc) with (dr, dc) = (origin_gt - origin_map) / 5 cm, an integer.

    Region: the cells where the frames showed the world at or below the band's top (0.89 m:
    the floor and the obstacle band), dilated by one cell. Not the whole explored channel:
    explored also holds the floor projections of surfaces above the band (ceiling, the tops
    of 0.9 m counters, the wall above them), under which the GT obstacle is hidden from the
    camera (with that region the IoU drops to ~0.6 from occlusion alone).

    Obstacles: the mapped obstacle channel vs the GT obstacle map, both restricted to the
    region, by `tolerant_iou` (one cell of tolerance). Semantics: each category channel vs
    the GT footprint of that category's faces inside the same height band (0.25-0.89 m, the
    band the mapper projects; a clock on the wall at 1.8 m is out of its sight by design),
    restricted to the region, pooled over the categories present there.
    """
    scene, td, mapper, seen_low = walk_house(seed)
    g = mapper.global_map
    off = (np.asarray(td.grid.origin_xy_m) - np.asarray(mapper.grid.origin_xy_m)) / C
    assert np.abs(off - np.round(off)).max() < 1e-6, "the two grids are not lattice-aligned"
    dc, dr = (int(v) for v in np.round(off))
    # a GT cell and the map cell under it describe the same world point
    np.testing.assert_allclose(td.grid.cell_center_m(7, 11), mapper.grid.cell_center_m(7 + dr, 11 + dc), atol=1e-9)
    # every low point the mapper received is explored
    assert not (seen_low & ~g[EXPLORED]).any()
    region = ndimage.binary_dilation(seen_low, K3)
    gt_obst = paste(g.shape[1:], dr, dc, td.obstacle) & region
    pred = g[OBSTACLE]
    assert not (pred & ~region).any()  # obstacles come from low points only
    iou_obst = tolerant_iou(pred & region, gt_obst)
    # mapped obstacle cells more than a cell from any GT obstacle: next to none
    stray = int((pred & ~ndimage.binary_dilation(paste(g.shape[1:], dr, dc, td.obstacle), K3)).sum())
    tri = face_triangles(scene)
    hit = total = 0
    present = []
    for k in range(NUM_SEMANTIC):
        band = rasterize_triangles(tri[scene.face_labels == k], td.grid, 0.25, mapper.config.obstacle_max_height_m)
        gt_k = paste(g.shape[1:], dr, dc, band) & region
        pred_k = g[2 + k] & region
        if not (gt_k.any() or pred_k.any()):
            continue
        present.append(SEMANTIC_CATEGORIES[k])
        hit += int((gt_k & ndimage.binary_dilation(pred_k, K3)).sum())
        total += int(gt_k.sum() + (pred_k & ~ndimage.binary_dilation(gt_k, K3)).sum())
    iou_sem = hit / total
    print(f"seed {seed}: obstacle IoU {iou_obst:.3f} ({int(pred.sum())} cells, {stray} stray), "
          f"semantic IoU {iou_sem:.3f} over {present}")
    assert pred.sum() > 300 and len(present) >= 3, "the walk saw too little to test anything"
    assert stray <= 0.01 * pred.sum(), f"{stray} mapped obstacle cells are more than a cell from any GT obstacle"
    assert iou_obst >= 0.8, f"obstacle IoU {iou_obst:.3f}"
    assert iou_sem >= 0.8, f"semantic IoU {iou_sem:.3f} over {present}"


# -- (3) the local window -----------------------------------------------------------------
EMPTY_DEPTH = np.zeros((120, 160), np.float32)
EMPTY_SEM = np.full((120, 160), -1, np.int16)


def test_reset_centres_the_agent_on_the_lattice():
    start = Pose(3.017, -2.983, 77.0)
    m = SemanticMapper()
    m.reset(start)
    ox, oy = m.grid.origin_xy_m
    for o in (ox, oy):
        assert abs(o / C - round(o / C)) < 1e-9, f"global origin {o} is not a multiple of the cell"
    assert round(ox / C) == math.floor(3.017 / C) - 240 and round(oy / C) == math.floor(-2.983 / C) - 240
    assert m.grid.shape == (N_GLOBAL, N_GLOBAL)
    assert m.agent_cell(start) == (240, 240)
    assert m.local_origin_rc == (120, 120)
    rc = m.agent_local_rc(start)
    assert (np.abs(rc - 120.5) <= 1.0).all(), rc
    lr, lc = m.local_grid.cell_index(np.array([start.x_m, start.y_m]))
    assert (int(lr), int(lc)) == (120, 120)
    assert m.local_map.shape == (NUM_MAP_CHANNELS, N_LOCAL, N_LOCAL)
    assert m.steps == 0 and not m.global_map.any()


def test_local_map_is_the_window_of_the_global_map(scene_kit):
    pose = VIEWS["from -x"][0]
    mapper, _ = map_scene(chair_kit(scene_kit), [pose])
    r0, c0 = mapper.local_origin_rc
    np.testing.assert_array_equal(mapper.local_map, mapper.global_map[:, r0 : r0 + N_LOCAL, c0 : c0 + N_LOCAL])
    # a world point is in the same cell through the local grid as through the global grid
    xy = np.array([1.83, 0.02])
    gr, gc = mapper.grid.cell_index(xy)
    lr, lc = mapper.local_grid.cell_index(xy)
    assert (int(lr) + r0, int(lc) + c0) == (int(gr), int(gc))
    assert mapper.local_map[OBSTACLE, lr, lc] == mapper.global_map[OBSTACLE, gr, gc]


def test_window_moves_only_on_reset_and_every_25_steps():
    start = Pose(0.0, 0.0, 0.0)
    m = SemanticMapper()
    m.reset(start)
    origins = [m.local_origin_rc]
    poses = [Pose(0.12 * k, -0.07 * k, 0.0) for k in range(1, 61)]
    for p in poses:
        m.update(EMPTY_DEPTH, EMPTY_SEM, p)
        origins.append(m.local_origin_rc)
    assert m.steps == 60
    for step in range(1, 61):
        if step % 25 == 0:
            r, c = m.agent_cell(poses[step - 1])
            assert origins[step] == (r - 120, c - 120), f"not re-centred at step {step}"
            assert origins[step] != origins[step - 1]
        else:
            assert origins[step] == origins[step - 1], f"the window moved at step {step}"
    # reset re-centres at once and restarts the count
    p = poses[-1]
    m.reset(p)
    r, c = m.agent_cell(p)
    assert m.steps == 0 and abs(r - 240) <= 1 and abs(c - 240) <= 1
    assert m.local_origin_rc == (r - 120, c - 120)


@pytest.mark.parametrize("start", [Pose(3.9, 1.9, 0.0), Pose(1.15, -2.35, 0.0), Pose(-4.8, 0.0, 0.0),
                                   Pose(7.2, -4.2, 0.0), Pose(0.0, 0.0, 0.0)])
def test_a_start_on_a_lattice_line_is_in_the_centre_cell(start):
    """Starts whose coordinates are multiples of 5 cm (as simulator poses often are) must
    land in the centre cell too, and the local window around it."""
    m = SemanticMapper()
    m.reset(start)
    assert m.agent_cell(start) == (240, 240)
    assert m.local_origin_rc == (120, 120)


@pytest.mark.parametrize("far, want", [
    (Pose(11.0, 0.0, 0.0), (120, 240)),
    (Pose(-11.0, 0.0, 180.0), (120, 0)),
    (Pose(0.3, 11.0, 90.0), (240, 126)),
    (Pose(-11.5, -11.8, 225.0), (0, 0)),
    (Pose(13.0, 11.0, 0.0), (240, 240)),  # off the global map altogether
])
def test_window_is_shifted_to_stay_inside_the_global_map(far, want):
    start = Pose(0.0, 0.0, 0.0)
    m = SemanticMapper()
    m.reset(start)
    depth = np.full((120, 160), 3.0, np.float32)  # a flat 'wall' 3 m ahead of the camera
    for _ in range(25):
        m.update(depth, EMPTY_SEM, far)
    assert m.local_origin_rc == want
    r0, c0 = m.local_origin_rc
    assert 0 <= r0 <= N_GLOBAL - N_LOCAL and 0 <= c0 <= N_GLOBAL - N_LOCAL
    assert m.local_map.shape == (NUM_MAP_CHANNELS, N_LOCAL, N_LOCAL)
    # the agent (when on the global map) is inside its local window
    r, c = m.agent_cell(far)
    if 0 <= r < N_GLOBAL and 0 <= c < N_GLOBAL:
        assert r0 <= r < r0 + N_LOCAL and c0 <= c < c0 + N_LOCAL
        lrc = m.agent_local_rc(far)
        assert (lrc >= 0).all() and (lrc < N_LOCAL).all()


def test_points_beyond_the_global_map_are_dropped():
    m = SemanticMapper()
    m.reset(Pose(0.0, 0.0, 0.0))
    depth = np.full((120, 160), 3.0, np.float32)
    m.update(depth, np.full((120, 160), CHAIR, np.int16), Pose(11.9, 0.0, 0.0))  # the points lie at x = 14.9 m
    assert not m.global_map.any()
    m.update(depth, np.full((120, 160), CHAIR, np.int16), Pose(8.013, 0.0, 0.0))  # at x = 11.013 m: inside
    assert m.global_map[OBSTACLE].any() and m.global_map[2 + CHAIR].any()
    X, _ = cell_centres_world(m)
    assert np.abs(X[m.global_map[OBSTACLE]] - 11.013).max() <= C


# -- (4) bad input ------------------------------------------------------------------------
@pytest.mark.parametrize("depth_shape, sem_shape", [
    ((100, 100), (100, 100)),
    ((120, 161), (120, 161)),
    ((121, 160), (121, 160)),
    ((160, 120), (160, 120)),  # transposed
    ((120, 160), (120, 150)),  # semantic does not match depth
    ((480, 1280), (480, 1280)),  # wider than the camera
    ((0, 0), (0, 0)),
])
def test_a_frame_that_does_not_fit_the_camera_raises(depth_shape, sem_shape):
    m = SemanticMapper()
    m.reset(Pose(0.0, 0.0, 0.0))
    with pytest.raises(ValueError):
        m.update(np.ones(depth_shape, np.float32), np.full(sem_shape, -1, np.int16), Pose(0.0, 0.0, 0.0))
    assert m.steps == 0 and not m.global_map.any()


def test_frames_at_any_dividing_stride_are_accepted():
    m = SemanticMapper()
    m.reset(Pose(0.0, 0.0, 0.0))
    for h, w in ((120, 160), (240, 320), (480, 640)):
        m.update(np.full((h, w), 2.0, np.float32), np.full((h, w), -1, np.int16), Pose(0.0, 0.0, 0.0))
    assert m.steps == 3 and m.global_map[OBSTACLE].any()


@pytest.mark.parametrize("kwargs", [
    {"cell_size_m": 0.0}, {"local_size_cells": 0}, {"local_size_cells": 481}, {"recenter_every_steps": 0},
    {"obstacle_min_height_m": 0.9}, {"obstacle_min_height_m": -0.1}, {"explored_closing_cells": 0},
])
def test_bad_mapper_config_raises(kwargs):
    with pytest.raises(ValueError):
        MapperConfig(**kwargs)


def test_the_mapper_keeps_the_box_of_the_explored_cells():
    """SemanticMapper.explored_box is mask_bbox of the explored channel after every frame
    (callers skip a pass over the map with it), None after a reset."""
    from datagen.explore.planner_state import mask_bbox

    scene, td = generate_house_with_topdown(2)
    sim = Simulator(scene, td, SimConfig(semantic_mode="gt"), rng=np.random.default_rng(0))
    free = np.argwhere(td.traversable)
    rng = np.random.default_rng(1)
    mapper = SemanticMapper(MapperConfig(global_size_cells=360, local_size_cells=120))
    for _start in range(2):
        r, c = free[rng.integers(len(free))]
        x, y = td.grid.cell_center_m(r, c)
        obs = sim.reset(Pose(float(x), float(y), float(rng.uniform(0, 360))))
        mapper.reset(obs.pose)
        assert mapper.explored_box is None
        for action in [TURN_LEFT] * 4 + [MOVE_FORWARD] * 6 + [TURN_RIGHT] * 3 + [MOVE_FORWARD] * 4:
            mapper.update(obs.depth_m, obs.semantic, obs.pose)
            assert mapper.explored_box == mask_bbox(mapper.global_map[EXPLORED])
            obs = sim.step(action)
    assert mapper.explored_box is not None

"""Checked observations (navigator/agent/observation.py, through Navigator.act): every frame
a new user might hand the navigator by mistake (depth in millimetres, all NaN, negative,
+inf everywhere, labels that a cast would wrap, a pose far outside the map, a dict) is a
ValueError naming the field and what was received, raised before anything is updated;
and the simulator's own frames (both semantic modes, a wall up close, open space, noisy
depth, whole episodes in a small procedural house) never trip the checks."""

from __future__ import annotations

import math
from dataclasses import replace
from types import SimpleNamespace

import numpy as np
import pytest

from datagen.explore.mapper import MapperConfig
from datagen.spec import MOVE_FORWARD, STOP, TURN_LEFT
from datagen.world.camera import CameraConfig, Pose
from datagen.world.houses import generate_house_with_topdown, house_seed
from datagen.world.simulator import SimConfig, Simulator
from datagen.world.topdown import clear_of_obstacles, compute_topdown
from navigator.agent.config import NavigatorConfig
from navigator.agent.navigator import Navigator
from navigator.agent.observation import ObservationConfig, parse_observation

CAM = CameraConfig()
H, W = CAM.height_px // CAM.map_stride, CAM.width_px // CAM.map_stride


def frame(depth=None, semantic=None, pose=(0.0, 0.0, 0.0), rgb=None) -> SimpleNamespace:
    depth = np.full((H, W), 2.0, np.float32) if depth is None else depth
    semantic = np.full((H, W), -1, np.int16) if semantic is None else semantic
    return SimpleNamespace(depth_m=depth, semantic=semantic, rgb=rgb, pose=pose)


def nav(config: NavigatorConfig | None = None) -> Navigator:
    n = Navigator(config or NavigatorConfig(strategy="random"))
    n.reset("chair")
    return n


@pytest.fixture(scope="module")
def house():
    scene, td = generate_house_with_topdown(house_seed("test", 0))
    clear = clear_of_obstacles(td.floor, td.obstacle, td.agent_radius_cells)
    return SimpleNamespace(scene=scene, td=td, clear=clear)


def free_poses(house, n: int, seed: int) -> list[Pose]:
    """n poses on free floor of the house, drawn with a seeded generator."""
    rows, cols = np.nonzero(house.clear)
    rng = np.random.default_rng(seed)
    out = []
    for i in rng.choice(len(rows), n, replace=False):
        x, y = house.td.grid.cell_center_m(rows[i], cols[i])
        out.append(Pose(float(x), float(y), float(rng.uniform(0, 360))))
    return out


def sim_of(house, **cfg) -> Simulator:
    return Simulator(house.scene, house.td, SimConfig(**cfg), rng=np.random.default_rng(1))


# -- depth ----------------------------------------------------------------------------------
BAD_DEPTH = {
    "millimetres": (np.full((H, W), 2000.0, np.float32), r"depth_m looks like millimetres.*median of 2000 m.*divide millimetres by 1000"),
    "all NaN": (np.full((H, W), np.nan, np.float32), rf"depth_m is finite on only 0\.0% of its {H} x {W} pixels \({H * W} NaN, 0 inf\)"),
    "negative": (np.full((H, W), -1.5, np.float32), rf"depth_m has {H * W} negative values.*min -1\.5"),
    "+inf everywhere": (np.full((H, W), np.inf, np.float32), rf"depth_m is finite on only 0\.0%.*\(0 NaN, {H * W} inf\)"),
    "-inf pixel": (np.where(np.arange(W) == 3, -np.inf, 2.0).astype(np.float32)[None].repeat(H, 0), r"depth_m has 120 negative.*min -inf"),
    "one return at 150 m": (np.where(np.arange(W) == 3, 150.0, 2.0).astype(np.float32)[None].repeat(H, 0), r"depth_m looks like millimetres.*maximum of 150 m"),
}


@pytest.mark.parametrize("case", list(BAD_DEPTH))
def test_implausible_depth_is_an_error_naming_depth_and_what_was_received(case):
    depth, match = BAD_DEPTH[case]
    with pytest.raises(ValueError, match=match):
        parse_observation(frame(depth), CAM)
    n = nav()
    with pytest.raises(ValueError, match=match):
        n.act(frame(depth))
    assert n.step == 0 and n.record is None and n._last_pose is None  # nothing updated


def test_a_real_frame_in_millimetres_is_refused_and_the_same_in_metres_accepted(house):
    obs = sim_of(house).reset(free_poses(house, 1, seed=3)[0])
    assert (obs.depth_m > 0).mean() > 0.3
    parse_observation(obs, CAM)
    with pytest.raises(ValueError, match=r"looks like millimetres.*divide millimetres by 1000"):
        parse_observation(replace(obs, depth_m=obs.depth_m * 1000), CAM)


def test_some_nan_or_inf_is_no_return_but_a_frame_mostly_so_is_refused():
    depth = np.full((H, W), 2.0, np.float32)
    depth[: H * 4 // 10] = np.nan  # 40 %: a sensor's holes, taken as no return
    depth[-5:] = np.inf
    got, _, _, _ = parse_observation(frame(depth), CAM)
    assert got.dtype == np.float32 and np.isfinite(got).all()
    assert (got[: H * 4 // 10] == 0).all() and (got[-5:] == 0).all() and (got[60:-5] == 2.0).all()
    assert np.isnan(depth[0, 0])  # the caller's array is not modified
    depth[: H * 6 // 10] = np.nan  # 60 %
    with pytest.raises(ValueError, match=r"finite on only 3\d\.\d%.*at least 50% must be"):
        parse_observation(frame(depth), CAM)
    # the share is configurable
    parse_observation(frame(depth), CAM, ObservationConfig(min_finite_fraction=0.3))


def test_zero_depth_everywhere_is_no_return_not_an_error():
    depth, labels, _, _ = parse_observation(frame(np.zeros((H, W), np.float32)), CAM)
    assert (depth == 0).all() and (labels == -1).all()


def test_the_depth_limits_are_configurable_and_validated():
    depth = np.full((H, W), 30.0, np.float32)  # 30 m: a hangar, say
    with pytest.raises(ValueError, match="millimetres"):
        parse_observation(frame(depth), CAM)
    loose = ObservationConfig(median_limit_m=50.0)
    parse_observation(frame(depth), CAM, loose)
    n = nav(NavigatorConfig(strategy="random", observation=loose))
    assert n.act(frame(depth)) in (MOVE_FORWARD, TURN_LEFT)
    for bad, match in [
        (dict(min_finite_fraction=0.0), "min_finite_fraction"), (dict(min_finite_fraction=1.5), "min_finite_fraction"),
        (dict(median_limit_m=-1.0), "median_limit_m"), (dict(depth_limit_m=math.inf), "depth_limit_m"),
        (dict(median_limit_m=200.0), "median_limit_m 200.0 exceeds depth_limit_m 100.0"),
        (dict(min_finite_fraction="half"), "min_finite_fraction"),
    ]:
        with pytest.raises(ValueError, match=match):
            ObservationConfig(**bad)
    # a median limit at or under the camera's range would refuse the camera's own frames
    with pytest.raises(ValueError, match=r"median_limit_m 4\.0 must exceed the camera's max_depth_m 5\.0"):
        NavigatorConfig(observation=ObservationConfig(median_limit_m=4.0))
    with pytest.raises(ValueError, match="must be an ObservationConfig"):
        NavigatorConfig(observation={"median_limit_m": 30.0})


# -- labels ---------------------------------------------------------------------------------
@pytest.mark.parametrize("value, dtype", [(65536, np.int32), (65535, np.uint16), (2**40, np.int64), (-2**31, np.int32),
                                          (15, np.int16), (256, np.uint32)])
def test_labels_are_range_checked_on_their_own_dtype_before_the_cast(value, dtype):
    sem = np.full((H, W), -1 if np.dtype(dtype).kind == "i" else 0, dtype)
    sem[5, 7] = value  # one pixel: int16(65536) would be 0, a chair
    with pytest.raises(ValueError, match=rf"semantic labels must be in -1\.\.14, got \S*{value}\S* \({np.dtype(dtype)}\)"):
        parse_observation(frame(semantic=sem), CAM)
    n = nav()
    with pytest.raises(ValueError, match="semantic"):
        n.act(frame(semantic=sem))
    assert not n.mapper.global_map.any()


def test_labels_of_wide_dtypes_within_range_are_accepted():
    sem = np.full((H, W), -1, np.int64)
    sem[0, 0], sem[1, 1] = 0, 14
    _, labels, _, _ = parse_observation(frame(semantic=sem), CAM)
    assert labels.dtype == np.int16 and labels[0, 0] == 0 and labels[1, 1] == 14 and (labels == -1).sum() == H * W - 2
    _, labels, _, _ = parse_observation(frame(semantic=np.full((H, W), 14, np.uint64)), CAM)
    assert (labels == 14).all()


# -- the pose and the global map ---------------------------------------------------------------
def test_a_pose_30_m_from_the_start_is_refused_before_any_update():
    n = nav()
    n.act(frame(pose=(0.0, 0.0, 0.0)))
    before = (n.mapper.global_map.copy(), n.step, n.record, n._last_pose, n.collisions, n.mapper.local_origin_rc)
    with pytest.raises(ValueError) as e:
        n.act(frame(pose=(30.0, 0.0, 0.0)))
    msg = str(e.value)
    assert "pose (30.00, 0.00) m lies outside the navigator's global map" in msg
    assert "x -12.00..12.00 m and y -12.00..12.00 m" in msg and "480 x 480 cells of 0.05 m" in msg
    assert "global_size_cells" in msg
    assert np.array_equal(n.mapper.global_map, before[0])
    assert (n.step, n.record, n._last_pose, n.collisions, n.mapper.local_origin_rc) == before[1:]
    n.act(frame(pose=(0.25, 0.0, 0.0)))  # the navigator goes on from where it was
    assert n.step == 2
    # far away in floats: no integer overflow on the way to the message
    with pytest.raises(ValueError, match="outside the navigator's global map"):
        n.act(frame(pose=(1e300, -1e300, 0.0)))


def test_a_larger_global_map_takes_the_pose_that_a_smaller_refuses():
    small = NavigatorConfig(strategy="random", mapper=MapperConfig(global_size_cells=240, local_size_cells=120))
    n = nav(small)
    n.act(frame(pose=(0.0, 0.0, 90.0)))
    with pytest.raises(ValueError, match=r"pose \(0\.00, 8\.00\) m .* y -6\.00\.\.6\.00 m .*240 x 240 cells"):
        n.act(frame(pose=(0.0, 8.0, 90.0)))
    n = nav(replace(small, mapper=MapperConfig(global_size_cells=480, local_size_cells=120)))
    n.act(frame(pose=(0.0, 0.0, 90.0)))
    n.act(frame(pose=(0.0, 8.0, 90.0)))
    assert n.step == 2


# -- the observation's form -------------------------------------------------------------------------
def test_a_dict_observation_is_accepted_and_acts_as_the_object(house):
    sim = sim_of(house)
    a, b = nav(), nav()
    obs = sim.reset(free_poses(house, 1, seed=5)[0])
    for _ in range(6):
        as_dict = {"depth_m": obs.depth_m, "semantic": obs.semantic, "pose": {"x_m": obs.pose.x_m, "y_m": obs.pose.y_m,
                                                                             "heading_deg": obs.pose.heading_deg}}
        action = a.act(obs)
        assert b.act(as_dict) == action  # no rgb key: None
        obs = sim.step(action)
    assert np.array_equal(a.mapper.global_map, b.mapper.global_map) and a.mapper.global_map[1].any()


@pytest.mark.parametrize(
    "obs, match",
    [
        ({"semantic": np.full((H, W), -1, np.int16), "pose": (0, 0, 0)}, r"depth_m must be a float \(120, 160\) array in metres, got nothing"),
        ({"depth_m": np.zeros((H, W), np.float32), "pose": (0, 0, 0)}, "semantic must be an array, got nothing"),
        ({"depth_m": np.zeros((H, W), np.float32), "semantic": np.full((H, W), -1, np.int16)}, "pose must be a Pose.*got nothing"),
        ((np.zeros((H, W)), None, None, (0, 0, 0)), r"Mapping with those keys; got tuple"),
        (None, "got NoneType None, which has no depth_m"),
        (frame(np.zeros((H, W), np.int32)), r"depth_m .* got an array of shape \(120, 160\), dtype int32"),
        (frame(np.zeros((H, 2 * W), np.float32)), r"depth_m .* got an array of shape \(120, 320\), dtype float32"),
        (frame(depth=[[1.0]]), r"depth_m .* got list \[\[1\.0\]\]"),
        (frame(semantic=np.zeros((H, W), np.float32)), r"semantic must be .* got an array of shape \(120, 160\), dtype float32"),
        (frame(rgb=np.zeros((H, W), np.uint8)), r"rgb must be .* got an array of shape \(120, 160\), dtype uint8"),
        (frame(pose="1,2"), "pose must be a Pose.*got str '1,2'"),
        (frame(pose={"x_m": 1.0, "y_m": 2.0}), r"pose must be a Pose.*got dict"),
        (frame(pose=(0.0, math.nan, 0.0)), "pose is not finite"),
    ],
)
def test_a_bad_form_names_the_field_and_what_was_received(obs, match):
    with pytest.raises(ValueError, match=match):
        parse_observation(obs, CAM)
    with pytest.raises(ValueError, match=match):
        nav().act(obs)


# -- the simulator's own frames pass ---------------------------------------------------------------
@pytest.mark.parametrize("sim_cfg", [dict(semantic_mode="gt"), dict(semantic_mode="detector"),
                                     dict(semantic_mode="detector", depth_noise_std_m=0.05)])
def test_episodes_of_a_small_house_never_trip_the_checks(house, sim_cfg):
    """Frontier exploration from 2 starts, 40 steps each: every frame is accepted as it
    is (walls up close and open space: the two tests below)."""
    checked = 0
    for start in free_poses(house, 2, seed=11):
        sim = sim_of(house, **sim_cfg)
        n = nav(NavigatorConfig(strategy="frontier", look_around_turns=2))
        obs = sim.reset(start)
        for _ in range(40):
            depth, _, _, _ = parse_observation(obs, CAM)
            assert depth is obs.depth_m  # finite everywhere: no copy
            action = n.act(obs)
            checked += 1
            if action == STOP:
                break
            obs = sim.step(action)
    assert checked >= 60 and n.mapper.global_map[0].any()


def test_a_wall_up_close_passes(house):
    """Forward into a wall until blocked, in 12 directions from 2 starts: the frames at
    contact (depth under the 0.5 m minimum: no return) are accepted."""
    sim = sim_of(house)
    shares = []
    for start in free_poses(house, 2, seed=2):
        for h in range(12):
            obs = sim.reset(Pose(start.x_m, start.y_m, 30.0 * h))
            for _ in range(80):
                obs = sim.step(MOVE_FORWARD)
                if obs.collided:
                    break
            parse_observation(obs, CAM)
            shares.append(float((obs.depth_m == 0).mean()))
    assert max(shares) > 0.9, max(shares)  # a frame with (almost) no return at all


def test_open_space_passes(scene_kit):
    """A floor of 40 x 40 m with nothing on it: the upper half of the frame has no return,
    the floor beyond 5 m neither."""
    kit = scene_kit()
    kit.floor(-20.0, -20.0, 20.0, 20.0)
    scene = kit.build()
    for mode in ("gt", "detector"):
        sim = Simulator(scene, compute_topdown(scene), SimConfig(semantic_mode=mode), rng=np.random.default_rng(0))
        n = nav()
        obs = sim.reset(Pose(0.0, 0.0, 0.0))
        assert (obs.depth_m == 0).mean() > 0.5 and (obs.depth_m > 0).any()
        for _ in range(8):
            obs = sim.step(n.act(obs))
        assert n.step == 8

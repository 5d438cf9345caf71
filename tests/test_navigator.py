"""The navigator (navigator/agent/navigator.py) and what it is made of: goal selection
(navigator/agent/strategies.py), distance sources (navigator/agent/distance.py), the oracle door
classifier (navigator/agent/doors.py), and one ObjectNav episode (navigator/runner.run_episode).

Selection is tested on hand-built arrays; the navigator end to end in the first procedural
test house with ground-truth semantics; the model distance with a tiny untrained export.
"""

from __future__ import annotations

import itertools
import json
import math
from types import SimpleNamespace

import cv2
import numpy as np
import pytest

from datagen.explore.mapper import MapperConfig, SemanticMapper
from datagen.world.bins import bin_midpoints_m
from datagen.world.camera import CameraConfig, Pose
from datagen.world.categories import (
    MAP_CHANNELS,
    NUM_SEMANTIC,
    TARGET_CATEGORIES,
    target_index,
)
from datagen.world.houses import house_seed
from datagen.world.simulator import (
    MOVE_FORWARD,
    STOP,
    TURN_LEFT,
    TURN_RIGHT,
    SimConfig,
    Simulator,
)
from datagen.world.topdown import GridSpec
from navigator.agent.config import NavigatorConfig
from navigator.agent.distance import ModelDistance, Prediction
from navigator.agent.navigator import Navigator
from navigator.agent.observation import parse_observation
from navigator.agent.record import StepRecord
from navigator.agent.strategies import TIE_M, sector_mask, select_goal
from navigator.eval.episodes import SuiteConfig, load_house, make_episodes
from navigator.eval.oracles import OracleDistance, OracleDoorClassifier
from navigator.eval.runner import run_episode

PARTITION = (1.0, 2.0, 4.0, 8.0, math.inf)
CAM = CameraConfig()
H, W = CAM.height_px // CAM.map_stride, CAM.width_px // CAM.map_stride


# -- fixtures -----------------------------------------------------------------------------
@pytest.fixture(scope="session")
def tiny_export(tmp_path_factory):
    """A width-4 untrained UNet exported with the default partition."""
    import torch

    from model.export import ExportConfig, save_export
    from model.network import DistanceUNet, UNetConfig

    torch.manual_seed(0)
    net = DistanceUNet(UNetConfig(width=4))
    assert net.config.num_bins == len(PARTITION) and net.config.num_targets == len(TARGET_CATEGORIES)
    folder = tmp_path_factory.mktemp("export") / "tiny"
    save_export(net.eval(), folder, ExportConfig(network=net.config, partition_m=PARTITION))
    return folder


@pytest.fixture(scope="module")
def house():
    scene, td, gt = load_house(house_seed("test", 0), world="small")
    return SimpleNamespace(scene=scene, td=td, gt=gt)


@pytest.fixture(scope="module")
def episodes(house):
    suite = SuiteConfig(world="small", num_houses=1, episodes_per_house=3, max_steps=300)
    eps = make_episodes(suite)
    assert eps and all(e.house_seed == house_seed("test", 0) for e in eps)
    return suite, eps


def gt_sim(house, rng_seed: int = 0) -> Simulator:
    return Simulator(house.scene, house.td, SimConfig(semantic_mode="gt"), rng=np.random.default_rng(rng_seed))


def obs_of(depth=None, semantic=None, rgb=None, pose=(0.0, 0.0, 0.0)):
    depth = np.full((H, W), 2.0, np.float32) if depth is None else depth
    semantic = np.full((H, W), -1, np.int16) if semantic is None else semantic
    return SimpleNamespace(depth_m=depth, semantic=semantic, rgb=rgb, pose=pose)


# -- select_goal ---------------------------------------------------------------------------
def arrays(shape=(5, 5)):
    """value_m, far, candidates, reach_m with nothing selectable."""
    return (np.full(shape, 5.0, np.float32), np.zeros(shape, bool), np.zeros(shape, bool), np.full(shape, np.inf, np.float32))


def test_cf_picks_min_value_and_pp_min_reach_plus_value():
    value, far, cand, reach = arrays()
    # A: value 1, reach 10 (sum 11); B: value 3, reach 2 (sum 5); C: value 4, reach 4 (sum 8)
    for rc, v, d in (((0, 0), 1.0, 10.0), ((2, 3), 3.0, 2.0), ((4, 1), 4.0, 4.0)):
        value[rc], reach[rc], cand[rc] = v, d, True
    cf = select_goal("cf", value, far, cand, reach)
    pp = select_goal("pp", value, far, cand, reach)
    assert cf.rc == (0, 0) and cf.score_m == pytest.approx(1.0)
    assert pp.rc == (2, 3) and pp.score_m == pytest.approx(5.0)
    assert not cf.restricted_to_doors and not pp.restricted_to_doors
    # a lower value off the candidates is ignored
    value[1, 1], reach[1, 1] = 0.1, 1.0
    assert select_goal("cf", value, far, cand, reach).rc == (0, 0)


def test_cf_ties_broken_by_smaller_reach():
    value, far, cand, reach = arrays()
    for rc, v, d in (((0, 4), 2.0, 6.0), ((3, 0), 2.0, 1.5), ((4, 4), 2.0, 3.0), ((1, 1), 2.5, 0.5)):
        value[rc], reach[rc], cand[rc] = v, d, True
    assert select_goal("cf", value, far, cand, reach).rc == (3, 0)
    # within TIE_M is a tie too: the nearer one wins although its value is a hair larger
    value[2, 2], reach[2, 2], cand[2, 2] = 2.0 + TIE_M / 2, 0.7, True
    assert select_goal("cf", value, far, cand, reach).rc == (2, 2)
    # beyond TIE_M it is not
    value[2, 2] = 2.0 + 3 * TIE_M
    assert select_goal("cf", value, far, cand, reach).rc == (3, 0)
    # a wider tie (tie_m): every candidate within tie_m of the best is a tie, the nearest wins;
    # PP has no tie rule
    assert select_goal("cf", value, far, cand, reach, tie_m=0.6).rc == (1, 1)
    assert select_goal("cf", value, far, cand, reach, tie_m=0.4).rc == (2, 2)
    assert select_goal("def", value, far, cand, reach, tie_m=0.6).rc == (1, 1)
    assert select_goal("pp", value, far, cand, reach, tie_m=0.6).rc == select_goal("pp", value, far, cand, reach).rc


def test_def_restricts_to_sector_when_door_is_seen():
    shape = (21, 21)
    value, far, cand, reach = arrays(shape)
    agent = (10.5, 10.5)  # the centre of cell (10, 10)
    behind, ahead = (10, 2), (10, 18)  # heading 0 looks along +col
    value[behind], reach[behind], cand[behind] = 1.0, 8.0, True
    value[ahead], reach[ahead], cand[ahead] = 3.0, 8.0, True
    kw = {"agent_rc": agent, "heading_deg": 0.0, "sector_deg": 120.0, "door_threshold": 0.5}
    got = select_goal("def", value, far, cand, reach, door_prob=0.5, **kw)
    assert got.rc == ahead and got.restricted_to_doors
    assert select_goal("def", value, far, cand, reach, door_prob=1.0, **kw).rc == ahead
    # below the threshold: CF
    got = select_goal("def", value, far, cand, reach, door_prob=0.49, **kw)
    assert got.rc == behind and not got.restricted_to_doors
    # facing away: the "behind" cell is ahead now
    got = select_goal("def", value, far, cand, reach, door_prob=0.9, **{**kw, "heading_deg": 180.0})
    assert got.rc == behind and got.restricted_to_doors
    # no candidate in the sector (heading +row): CF
    got = select_goal("def", value, far, cand, reach, door_prob=0.9, **{**kw, "heading_deg": 90.0})
    assert got.rc == behind and not got.restricted_to_doors
    # a sector candidate that is unreachable does not count
    reach[ahead] = np.inf
    got = select_goal("def", value, far, cand, reach, door_prob=0.9, **kw)
    assert got.rc == behind and not got.restricted_to_doors
    # DEF needs the agent's cell once the door is seen
    with pytest.raises(ValueError, match="agent"):
        select_goal("def", value, far, cand, reach, door_prob=0.9)


def test_none_when_every_candidate_is_far_or_there_is_none():
    value, far, cand, reach = arrays()
    for s in ("pp", "cf", "def"):
        assert select_goal(s, value, far, cand, reach, agent_rc=(2.5, 2.5), door_prob=1.0) is None
    cand[1, 1] = cand[3, 3] = True
    reach[1, 1] = reach[3, 3] = 2.0
    far[1, 1] = far[3, 3] = True
    for s in ("pp", "cf", "def"):
        assert select_goal(s, value, far, cand, reach, agent_rc=(2.5, 2.5), door_prob=1.0) is None
    far[3, 3] = False
    for s in ("pp", "cf", "def"):
        assert select_goal(s, value, far, cand, reach, agent_rc=(2.5, 2.5), door_prob=1.0) is not None
    # far cells off the candidates do not matter
    far[:] = True
    far[3, 3] = False
    assert select_goal("cf", value, far, cand, reach) is not None


def test_far_cells_never_chosen_inside_a_tie_for_pp_or_as_the_kept_goal():
    value, far, cand, reach = arrays()
    # N: a near reading, value 2.0, reach 6; F: far, value 2.2 (within the tie), reach 1
    n, f = (0, 0), (4, 4)
    for rc, v, d in ((n, 2.0, 6.0), (f, 2.2, 1.0)):
        value[rc], reach[rc], cand[rc] = v, d, True
    assert select_goal("cf", value, far, cand, reach, tie_m=0.5).rc == f  # F is not far yet
    far[f] = True
    for s in ("cf", "def"):
        assert select_goal(s, value, far, cand, reach, tie_m=0.5, agent_rc=(2.5, 2.5)).rc == n
    # PP: F's reach + value (3.2) beats N's (8.0), but F is far
    assert select_goal("pp", value, far, cand, reach).rc == n
    # a far previous goal is not kept, whatever the margin
    got = select_goal("cf", value, far, cand, reach, previous_rc=f, keep_margin_m=10.0)
    assert got.rc == n and got.score_m == pytest.approx(2.0)
    # DEF inside the sector: only the non-far cells there
    agent = (2.5, 2.5)
    kw = {"agent_rc": agent, "heading_deg": 45.0, "sector_deg": 90.0, "door_prob": 1.0}
    got = select_goal("def", value, far, cand, reach, **kw)  # F is the only sector cell, and far
    assert got.rc == n and not got.restricted_to_doors


def test_unreachable_cells_never_chosen():
    value, far, cand, reach = arrays()
    cand[:] = True
    value[:] = np.arange(25, dtype=np.float32).reshape(5, 5)  # (0, 0) has the least value
    reach[:] = 3.0
    reach[0, 0] = reach[0, 1] = np.inf
    for s in ("cf", "pp"):
        assert select_goal(s, value, far, cand, reach).rc == (0, 2)
    reach[:] = np.inf
    for s in ("cf", "pp", "def"):
        assert select_goal(s, value, far, cand, reach, agent_rc=(2.5, 2.5), door_prob=1.0) is None


def test_hysteresis_keeps_previous_goal_within_margin():
    value, far, cand, reach = arrays()
    best, prev = (0, 0), (4, 4)
    value[best], reach[best], cand[best] = 2.0, 3.0, True
    value[prev], reach[prev], cand[prev] = 2.2, 3.1, True
    got = select_goal("cf", value, far, cand, reach, previous_rc=prev, keep_margin_m=0.25)
    assert got.rc == prev and got.score_m == pytest.approx(2.2)
    got = select_goal("cf", value, far, cand, reach, previous_rc=prev, keep_margin_m=0.1)
    assert got.rc == best
    # PP scores reach + value: 5.0 against 5.3
    assert select_goal("pp", value, far, cand, reach, previous_rc=prev, keep_margin_m=0.35).rc == prev
    assert select_goal("pp", value, far, cand, reach, previous_rc=prev, keep_margin_m=0.25).rc == best
    # a previous goal that is no longer a candidate is dropped
    cand[prev] = False
    assert select_goal("cf", value, far, cand, reach, previous_rc=prev, keep_margin_m=10.0).rc == best
    cand[prev], reach[prev] = True, np.inf
    assert select_goal("cf", value, far, cand, reach, previous_rc=prev, keep_margin_m=10.0).rc == best


def test_select_goal_rejects_bad_strategy_and_shapes():
    value, far, cand, reach = arrays()
    with pytest.raises(ValueError, match="'oracle'"):
        select_goal("oracle", value, far, cand, reach)
    with pytest.raises(ValueError, match="'zz'"):
        select_goal("zz", value, far, cand, reach)
    with pytest.raises(ValueError, match="shape") as e:
        select_goal("cf", value, far, cand, np.zeros((5, 6), np.float32))
    assert "reach_m" in str(e.value) and "(5, 6)" in str(e.value) and "(5, 5)" in str(e.value)


def test_sector_mask_geometry():
    shape = (21, 21)
    agent = (10.5, 10.5)

    def inside(heading, rc, sector=120.0):
        return bool(sector_mask(shape, agent, heading, sector)[rc])

    # heading 0: +col; 90: +row (rows grow with +y, counter-clockwise from +x)
    assert inside(0, (10, 18)) and not inside(0, (10, 2)) and not inside(0, (18, 10)) and not inside(0, (2, 10))
    assert inside(90, (18, 10)) and not inside(90, (2, 10)) and not inside(90, (10, 18))
    assert inside(180, (10, 2)) and not inside(180, (10, 18))
    assert inside(270, (2, 10)) and not inside(270, (18, 10))
    assert inside(-90, (2, 10))
    # 45 degrees is inside a 120-degree sector, 70 is not
    assert inside(0, (15, 15)) and inside(0, (5, 15))
    assert not inside(0, (20, 13))  # atan2(10, 3) = 73 deg
    assert inside(90, (15, 15)) and not inside(90, (15, 20)) and inside(90, (20, 15))
    # wrap-around at 0 / 360
    assert inside(350, (9, 20), 40.0) and inside(10, (9, 20), 40.0)  # atan2(-1, 10) = -6 deg
    assert not inside(350, (4, 20), 40.0) and inside(340, (4, 20), 40.0)  # atan2(-6, 10) = -31 deg
    assert inside(10, (11, 20), 10.0) and not inside(0, (11, 20), 10.0) and not inside(-10, (11, 20), 20.0)  # +6 deg
    # the cells inside against a brute force angle
    m = sector_mask(shape, agent, 30.0, 120.0)
    rr, cc = np.mgrid[:21, :21]
    ang = np.degrees(np.arctan2(rr + 0.5 - 10.5, cc + 0.5 - 10.5))
    off = np.abs((ang - 30.0 + 180.0) % 360.0 - 180.0)
    clear = np.abs(off - 60.0) > 1e-3
    assert np.array_equal(m[clear], (off <= 60.0)[clear])
    assert sector_mask(shape, agent, 123.0, 360.0).all()
    big = sector_mask((400, 400), (200.0, 200.0), 77.0, 120.0)
    yy, xx = np.mgrid[:400, :400]
    disk = (yy + 0.5 - 200) ** 2 + (xx + 0.5 - 200) ** 2 <= 190**2
    assert big[disk].mean() == pytest.approx(1 / 3, abs=0.005)


def test_sector_mask_on_a_crop_is_the_whole_maps_bit_for_bit():
    """The navigator chooses goals on a crop of its map (Navigator.work_box): with the crop's
    origin the sector is computed in map cells, so a cell on the sector's edge falls the
    same way as on the whole map (an agent position relative to the crop rounds otherwise
    in float32)."""
    rng = np.random.default_rng(0)
    for _ in range(300):
        agent = (float(rng.uniform(100, 860)), float(rng.uniform(100, 860)))
        heading = float(rng.uniform(0, 360))
        whole = sector_mask((960, 960), agent, heading, 120.0)
        r0, c0 = int(rng.integers(0, 400)), int(rng.integers(0, 400))
        crop = sector_mask((300, 350), agent, heading, 120.0, origin_rc=(r0, c0))
        assert np.array_equal(crop, whole[r0 : r0 + 300, c0 : c0 + 350])


# -- observations and construction --------------------------------------------------------
def random_nav() -> Navigator:
    nav = Navigator(NavigatorConfig(strategy="random"))
    nav.reset("chair")
    return nav


@pytest.mark.parametrize(
    "obs, field",
    [
        (obs_of(depth=np.zeros((H, W + 1), np.float32)), "depth_m"),
        (obs_of(depth=np.zeros((W, H), np.float32)), "depth_m"),
        (obs_of(depth=np.zeros((H, W), np.int32)), "depth_m"),
        (obs_of(depth=np.zeros((H, W), np.uint16)), "depth_m"),
        (SimpleNamespace(semantic=np.full((H, W), -1, np.int16), rgb=None, pose=(0, 0, 0)), "depth_m"),
        (obs_of(semantic=np.full((H + 1, W), -1, np.int16)), "semantic"),
        (obs_of(semantic=np.zeros((NUM_SEMANTIC - 1, H, W), bool)), "semantic"),
        (obs_of(semantic=np.zeros((NUM_SEMANTIC, H, W), np.uint8)), "semantic"),
        (obs_of(semantic=np.zeros((H, W), np.float32)), "semantic"),
        (obs_of(semantic=np.full((H, W), NUM_SEMANTIC, np.int16)), "semantic"),
        (obs_of(semantic=np.full((H, W), -2, np.int16)), "semantic"),
        (obs_of(semantic=[[0]]), "semantic"),
        (obs_of(rgb=np.zeros((H, W), np.uint8)), "rgb"),
        (obs_of(pose=(1.0, 2.0)), "pose"),
        (obs_of(pose=None), "pose"),
        (obs_of(pose=("a", 0, 0)), "pose"),
        (obs_of(pose=(0.0, float("nan"), 0.0)), "pose"),
        (obs_of(pose=Pose(0.0, 0.0, float("inf"))), "pose"),
    ],
)
def test_bad_observation_names_the_field(obs, field):
    with pytest.raises(ValueError, match=field):
        parse_observation(obs, CAM)
    nav = random_nav()
    with pytest.raises(ValueError, match=field):
        nav.act(obs)


def test_labels_at_the_range_ends_are_accepted():
    sem = np.full((H, W), -1, np.int16)
    sem[0, 0], sem[1, 1] = 0, NUM_SEMANTIC - 1
    _, labels, rgb, pose = parse_observation(obs_of(semantic=sem.astype(np.int64), pose=[1, 2, 3]), CAM)
    assert np.array_equal(labels, sem) and rgb is None and pose == Pose(1.0, 2.0, 3.0)


def test_bool_masks_equal_label_form(house, episodes):
    sim = gt_sim(house)
    obs = sim.reset(Pose(*episodes[1][0].start))
    labels = obs.semantic
    assert (labels >= 0).any(), "the test frame should see some category"
    masks = np.stack([labels == k for k in range(NUM_SEMANTIC)])
    as_masks = SimpleNamespace(depth_m=obs.depth_m, semantic=masks, rgb=None, pose=obs.pose)
    _, got, _, _ = parse_observation(as_masks, CAM)
    assert got.shape == labels.shape and np.array_equal(got, labels)
    a, b = random_nav(), random_nav()
    assert a.act(obs) == b.act(as_masks)
    assert np.array_equal(a.mapper.global_map, b.mapper.global_map)
    assert np.array_equal(a.votes, b.votes)


def test_reset_and_act_order():
    nav = Navigator(NavigatorConfig(strategy="frontier"))
    with pytest.raises(RuntimeError, match="reset"):
        nav.act(obs_of())
    with pytest.raises(ValueError) as e:
        nav.reset("sofa")
    msg = str(e.value)
    assert "'sofa'" in msg and all(c in msg for c in TARGET_CATEGORIES)


def test_strategies_need_their_sources(house):
    oracle = OracleDistance(house.gt, house.td.grid)
    for s in ("pp", "cf", "def", "oracle"):
        with pytest.raises(ValueError, match="distance"):
            Navigator(NavigatorConfig(strategy=s))
    with pytest.raises(ValueError, match="door"):
        Navigator(NavigatorConfig(strategy="def"), oracle)
    with pytest.raises(ValueError, match="'best'"):
        NavigatorConfig(strategy="best")
    Navigator(NavigatorConfig(strategy="def"), oracle, OracleDoorClassifier(house.td))
    for s in ("pp", "cf", "oracle"):
        Navigator(NavigatorConfig(strategy=s), oracle)
    for s in ("random", "frontier"):
        Navigator(NavigatorConfig(strategy=s))


# -- exports -------------------------------------------------------------------------------
def test_from_export_loads(tiny_export):
    nav = Navigator.from_export(tiny_export, strategy="pp")
    assert nav.config.strategy == "pp" and isinstance(nav.distance, ModelDistance)
    assert nav.distance.partition_m == PARTITION
    nav = Navigator.from_export(tiny_export, strategy="def", config=NavigatorConfig(bin_value="midpoint"),
                                door_classifier=lambda rgb, depth, pose: 0.0)
    assert nav.config.strategy == "def" and nav.config.bin_value == "midpoint" and nav.distance.bin_value == "midpoint"


@pytest.mark.parametrize("edit", ["version", "no_partition"])
def test_from_export_rejects_bad_config(tiny_export, tmp_path, edit):
    import shutil

    folder = tmp_path / "bad"
    shutil.copytree(tiny_export, folder)
    cfg_path = folder / "config.json"
    raw = json.loads(cfg_path.read_text())
    if edit == "version":
        raw["format_version"] = raw["format_version"] + 1
    else:
        del raw["partition_m"]
    cfg_path.write_text(json.dumps(raw))
    with pytest.raises(ValueError) as e:
        Navigator.from_export(folder)
    assert str(cfg_path) in str(e.value)
    assert ("format_version" if edit == "version" else "partition_m") in str(e.value)


# -- distance sources ----------------------------------------------------------------------
def random_map(seed=0, n=240):
    rng = np.random.default_rng(seed)
    m = rng.random((len(MAP_CHANNELS), n, n)) < 0.2
    m[1, 60:180, 60:180] = True
    return m


@pytest.mark.parametrize("bin_value", ["expected", "midpoint"])
def test_model_distance_predict(tiny_export, bin_value):
    src = ModelDistance.from_export(tiny_export, bin_value=bin_value)
    n = src.local_size_cells
    grid = GridSpec((0.0, 0.0), (n, n), 0.05)
    p = src.predict(random_map(), grid)
    assert isinstance(p, Prediction) and p.partition_m == PARTITION
    shape = (len(TARGET_CATEGORIES), n, n)
    assert p.value_m.shape == p.bins.shape == p.far.shape == shape
    assert p.value_m.dtype == np.float32 and p.bins.dtype == np.int8 and p.far.dtype == bool
    mids = bin_midpoints_m(PARTITION).astype(np.float32)
    assert np.isfinite(p.value_m).all()
    assert p.bins.min() >= 0 and p.bins.max() < len(PARTITION)
    assert np.array_equal(p.far, p.bins == len(PARTITION) - 1)
    if bin_value == "expected":
        assert (p.value_m >= mids.min() - 1e-5).all() and (p.value_m <= mids.max() + 1e-5).all()
        assert len(np.unique(p.value_m)) > len(PARTITION)  # a probability-weighted mean, not a midpoint
    else:
        assert np.isin(p.value_m, mids).all()
        assert np.array_equal(p.value_m, mids[p.bins.astype(np.int64)])


def test_model_distance_bins_match_the_network(tiny_export):
    import torch

    from model.export import load_export

    src = ModelDistance.from_export(tiny_export, bf16=False)
    net, cfg = load_export(tiny_export)
    m = random_map(1)
    with torch.no_grad():
        logits = net(torch.from_numpy(m.astype(np.float32))[None])[0].numpy()
    n = cfg.local_size_cells
    logits = logits.reshape(len(TARGET_CATEGORIES), len(PARTITION), n, n)
    top2 = np.sort(logits, axis=1)
    clear = top2[:, -1] - top2[:, -2] > 1e-4
    got = src.predict(m)
    assert np.array_equal(got.bins[clear], logits.argmax(1)[clear])
    prob = np.exp(logits - logits.max(1, keepdims=True))
    prob /= prob.sum(1, keepdims=True)
    expected = (prob * bin_midpoints_m(PARTITION)[None, :, None, None]).sum(1)
    np.testing.assert_allclose(got.value_m, expected, atol=1e-4)


def test_model_distance_rejects_wrong_map_shape(tiny_export):
    src = ModelDistance.from_export(tiny_export)
    for shape in ((17, 120, 120), (16, 240, 240), (1, 17, 240, 240)):
        with pytest.raises(ValueError, match="shape"):
            src.predict(np.zeros(shape, bool))
    with pytest.raises(ValueError, match="bin_value"):
        ModelDistance.from_export(tiny_export, bin_value="mode")


def per_cell_crop(gt: np.ndarray, house_grid: GridSpec, local_grid: GridSpec) -> np.ndarray:
    """The GT under each local cell's centre, found through world coordinates."""
    n_r, n_c = local_grid.shape
    rr, cc = np.mgrid[:n_r, :n_c]
    xy = local_grid.cell_center_m(rr, cc)
    r, c = house_grid.cell_index(xy)
    h, w = gt.shape[1:]
    ok = (r >= 0) & (r < h) & (c >= 0) & (c < w)
    out = np.full((gt.shape[0], n_r, n_c), np.inf, np.float32)
    out[:, ok] = gt[:, r[ok], c[ok]]
    return out


def test_oracle_crop_equals_the_gt_under_the_window(house):
    gt, hg = house.gt, house.td.grid
    n = 240
    src = OracleDistance(gt, hg, n)
    c = hg.cell_size_m
    ox, oy = hg.origin_xy_m
    for dc, dr in ((0, 0), (7, -13), (-100, 30), (150, -200)):
        lg = GridSpec((ox + dc * c, oy + dr * c), (n, n), c)
        got = src.crop(lg)
        assert got.shape == (len(TARGET_CATEGORIES), n, n)
        np.testing.assert_array_equal(got, per_cell_crop(gt, hg, lg))
        # and a direct slice where the window overlaps the house
        r0, c0 = max(dr, 0), max(dc, 0)
        r1, c1 = min(dr + n, gt.shape[1]), min(dc + n, gt.shape[2])
        np.testing.assert_array_equal(got[:, r0 - dr : r1 - dr, c0 - dc : c1 - dc], gt[:, r0:r1, c0:c1])
    # the mapper's window of an agent standing in the house
    mapper = SemanticMapper(MapperConfig())
    rows, cols = np.nonzero(house.td.traversable)
    for i in (0, len(rows) // 2, len(rows) - 1):
        x, y = hg.cell_center_m(rows[i], cols[i])
        mapper.reset(Pose(float(x), float(y), 0.0))
        lg = mapper.local_grid
        got = src.crop(lg)
        np.testing.assert_array_equal(got, per_cell_crop(gt, hg, lg))
        ar, ac = mapper.agent_local_rc(Pose(float(x), float(y), 0.0)).astype(int)
        assert got[:, ar, ac].tolist() == gt[:, rows[i], cols[i]].tolist()
        pred = src.predict(mapper.local_map, lg)
        np.testing.assert_array_equal(pred.value_m, got)
    with pytest.raises(ValueError, match="cell"):
        src.crop(GridSpec((ox, oy), (n, n), 0.1))


def test_oracle_far_marks_the_last_bin(house):
    """navigator/agent/distance.py: "far" marks the last (open) bin; "for the regression model and
    the oracle, cells at or beyond the last finite edge of the default partition (8 m)". A
    perfect model would put those cells in the last bin, and the strategies then explore
    randomly; unreachable cells (inf) are far too."""
    gt, hg = house.gt, house.td.grid
    src = OracleDistance(gt, hg, 240)
    lg = GridSpec(hg.origin_xy_m, (240, 240), hg.cell_size_m)
    p = src.predict(np.zeros((len(MAP_CHANNELS), 240, 240), bool), lg)
    assert ((p.value_m >= 8.0) & np.isfinite(p.value_m)).any(), "the test house should have cells 8 m or more from a target"
    last = len(src.partition_m) - 1
    assert np.array_equal(p.bins, np.searchsorted([1.0, 2.0, 4.0, 8.0], p.value_m, side="right"))
    wrong = int((p.far != (p.bins == last)).sum())
    assert wrong == 0, f"{wrong} cells where far differs from 'in the last bin' (value >= 8 m or inf)"
    assert np.array_equal(p.far, ~(p.value_m < 8.0))


# -- episodes in a real house --------------------------------------------------------------
class Counting:
    def __init__(self, inner):
        self.inner, self.partition_m, self.calls = inner, inner.partition_m, 0

    def predict(self, local_map, local_grid):
        self.calls += 1
        return self.inner.predict(local_map, local_grid)


class Recording:
    """A navigator that records the actions another one returns."""

    def __init__(self, inner):
        self.inner, self.actions = inner, []

    def reset(self, goal):
        self.inner.reset(goal)
        self.actions = []

    def act(self, obs):
        a = self.inner.act(obs)
        self.actions.append(a)
        return a

    def __getattr__(self, name):
        return getattr(self.inner, name)


class PathSim:
    """A Simulator that remembers every pose it reported."""

    def __init__(self, sim):
        self.sim, self.poses = sim, []
        self.topdown = sim.topdown

    def reset(self, pose):
        obs = self.sim.reset(pose)
        self.poses = [obs.pose]
        return obs

    def step(self, action):
        obs = self.sim.step(action)
        self.poses.append(obs.pose)
        return obs


def path_length(poses) -> float:
    return float(sum(math.hypot(b.x_m - a.x_m, b.y_m - a.y_m) for a, b in itertools.pairwise(poses)))


@pytest.fixture(scope="module")
def oracle_runs(house, episodes):
    suite, eps = episodes
    out = []
    for spec in eps:
        nav = Recording(Navigator(NavigatorConfig(strategy="oracle"), OracleDistance(house.gt, house.td.grid)))
        sim = PathSim(gt_sim(house))
        rec = run_episode(nav, sim, spec, house.gt, suite)
        out.append((spec, rec, list(nav.actions), list(sim.poses)))
    return out


def test_oracle_navigator_succeeds(oracle_runs):
    assert any(rec["success"] for _, rec, _, _ in oracle_runs)


def test_records_spl_and_path(oracle_runs, house):
    for spec, rec, actions, poses in oracle_runs:
        assert 0.0 <= rec["spl"] <= 1.0
        assert rec["steps"] == len(actions) <= 300
        assert rec["stopped"] == (actions[-1] == STOP)
        p = path_length(poses)
        assert rec["path_m"] == pytest.approx(p, abs=5e-4)
        assert rec["geodesic_m"] == spec.geodesic_m
        r, c = house.td.grid.cell_index(np.array([poses[-1].x_m, poses[-1].y_m]))
        d_end = float(house.gt[target_index(spec.goal), r, c])
        assert rec["success"] == (rec["stopped"] and d_end <= 1.0)
        if not rec["success"]:
            assert rec["spl"] == 0.0
        else:
            assert rec["spl"] == pytest.approx(min(1.0, spec.geodesic_m / p), abs=1e-6)
            # the recorded (rounded) path gives the same SPL up to the rounding
            assert rec["spl"] == pytest.approx(min(1.0, rec["geodesic_m"] / rec["path_m"]), abs=1e-3)


def test_predict_interval(house, episodes):
    """A prediction is due every third step from the end of a 4-turn look-around (steps 4,
    7, 10, ...), never during the turns in place, and is made at the first step from then
    on that chooses a goal (exploring): not while the agent drives to a mapped target. The
    mid-term goal is re-chosen on each step with a new prediction, and in between only when
    there is no goal (the last one reached or failed)."""
    suite, eps = episodes
    suite = SuiteConfig(world="small", num_houses=1, episodes_per_house=3, max_steps=60)
    target_on_cadence = 0
    for spec in eps[:3]:
        src = Counting(OracleDistance(house.gt, house.td.grid))
        nav = Navigator(NavigatorConfig(strategy="oracle", predict_every_steps=3, look_around_turns=4), src)
        chosen, modes, predicted = [], {}, []
        choose, act = nav._choose, nav.act

        def spy_choose(*args, nav=nav, choose=choose, chosen=chosen):
            chosen.append((nav.step, nav.goal_rc is None))
            return choose(*args)

        def spy_act(obs, nav=nav, act=act, modes=modes, src=src, predicted=predicted):
            step, calls = nav.step, src.calls
            action = act(obs)
            modes[step] = nav.mode
            if src.calls > calls:
                assert src.calls == calls + 1 and nav.prediction_step == step
                predicted.append(step)
            return action

        nav._choose, nav.act = spy_choose, spy_act
        rec = run_episode(nav, gt_sim(house), spec, house.gt, suite)
        assert rec["steps"] >= 6
        exploring = {t for t, m in modes.items() if m in ("goal", "random")}
        assert min(modes) == 0 and all(modes[t] != "goal" for t in range(4) if t in modes)
        assert set(predicted) <= exploring and all(t >= 4 for t in predicted)
        # one prediction per cadence window [4 + 3k, 7 + 3k) that explores, at its first such step
        windows = {}
        for t in sorted(exploring):
            if t >= 4:
                windows.setdefault((t - 4) // 3, t)
        assert predicted == sorted(windows.values())
        on_cadence = {t for t in modes if t >= 4 and (t - 4) % 3 == 0}
        assert (on_cadence & exploring) <= set(predicted)
        target_on_cadence += len({t for t in on_cadence if modes[t] == "target"})
        assert all(t in predicted or no_goal for t, no_goal in chosen)
        assert set(predicted) <= {t for t, _ in chosen}
    assert target_on_cadence > 0  # some due steps drove to a mapped target: no network there


class Scripted:
    """A navigator stand-in that plays a list of actions (then STOP): reset, act, record."""

    def __init__(self, actions):
        self.script = list(actions)
        self.goals = []

    def reset(self, goal):
        self.goals.append(goal)
        self.i, self.record = 0, None

    def act(self, obs):
        a = self.script[self.i] if self.i < len(self.script) else STOP
        self.record = StepRecord(
            step=self.i, action=a, mode="random", goal_category=self.goals[-1], goal_rc=None, pose=obs.pose,
            local_map=np.zeros((len(MAP_CHANNELS), 4, 4), bool), local_origin_rc=(0, 0), local_grid=GridSpec((0.0, 0.0), (4, 4), 0.05),
            agent_rc=(0.5, 0.5), prediction=None, prediction_origin_rc=(0, 0), prediction_step=-1, goal_distance_m=None,
            target_distance_m=math.inf, door_prob=0.0, collisions=0,
        )
        self.i += 1
        return a


def replay(house, spec, actions):
    """Poses of the scripted actions from the episode's start, walked here."""
    sim = gt_sim(house)
    poses = [sim.reset(Pose(*spec.start)).pose]
    for a in actions:
        poses.append(sim.step(a).pose)
    return poses


def final_distance(house, spec, pose) -> float:
    r, c = house.td.grid.cell_index(np.array([pose.x_m, pose.y_m]))
    return float(house.gt[target_index(spec.goal), r, c])


def test_run_episode_against_a_scripted_navigator(house, oracle_runs):
    spec, _, actions, _ = next(r for r in oracle_runs if r[1]["success"])
    moves = actions[:-1]
    assert STOP not in moves and MOVE_FORWARD in moves
    suite = SuiteConfig(world="small", num_houses=1, max_steps=300)
    # 1. the successful run's moves, then STOP
    nav = Scripted(moves)
    got = run_episode(nav, gt_sim(house), spec, house.gt, suite)
    poses = replay(house, spec, moves)
    p = path_length(poses)
    d = final_distance(house, spec, poses[-1])
    assert d <= 1.0
    assert nav.goals == [spec.goal]
    assert got["success"] and got["stopped"] and got["steps"] == len(moves) + 1
    assert got["path_m"] == pytest.approx(p, abs=5e-4)
    assert got["spl"] == pytest.approx(min(1.0, spec.geodesic_m / p), abs=1e-6)
    assert got["final_distance_m"] == pytest.approx(d)
    # 2. the same moves without the STOP: the step limit ends it, no success
    short = SuiteConfig(world="small", num_houses=1, max_steps=len(moves))
    got = run_episode(Scripted(moves), gt_sim(house), spec, house.gt, short)
    assert not got["stopped"] and not got["success"] and got["spl"] == 0.0 and got["steps"] == len(moves)
    assert got["path_m"] == pytest.approx(p, abs=5e-4)
    # 3. a detour: turn around, walk (into walls), turn, STOP far from the goal
    detour = [TURN_LEFT] * 6 + [MOVE_FORWARD] * 12 + [TURN_RIGHT] * 3 + [MOVE_FORWARD] * 5
    got = run_episode(Scripted(detour), gt_sim(house), spec, house.gt, suite)
    poses = replay(house, spec, detour)
    p = path_length(poses)
    d = final_distance(house, spec, poses[-1])
    assert got["stopped"] and got["steps"] == len(detour) + 1
    assert got["path_m"] == pytest.approx(p, abs=5e-4)
    assert got["success"] == (d <= 1.0)
    expect = (spec.geodesic_m / max(spec.geodesic_m, p)) if d <= 1.0 else 0.0
    assert got["spl"] == pytest.approx(expect, abs=1e-6)
    # 4. STOP at once: no path, the start is >= 2 m from the goal
    got = run_episode(Scripted([]), gt_sim(house), spec, house.gt, suite)
    assert got["steps"] == 1 and got["path_m"] == 0.0 and got["stopped"] and not got["success"] and got["spl"] == 0.0
    assert got["final_distance_m"] == pytest.approx(spec.geodesic_m + 1.0, abs=1e-5)


# -- the oracle door classifier ------------------------------------------------------------
def test_oracle_door_classifier(house):
    td, scene = house.td, house.scene
    assert scene.doors
    doors = OracleDoorClassifier(td)
    sim = gt_sim(house)
    rows, cols = np.nonzero(td.traversable)
    xy = td.grid.cell_center_m(rows, cols)
    rng = np.random.default_rng(0)
    seen = 0
    for door in scene.doors:
        cx, cy = door.center_xy_m
        dist = np.hypot(xy[:, 0] - cx, xy[:, 1] - cy)
        idx = np.flatnonzero((dist >= 1.0) & (dist <= 1.5))
        for i in rng.permutation(idx)[:4]:
            x, y = xy[i]
            heading = math.degrees(math.atan2(cy - y, cx - x))
            obs = sim.reset(Pose(float(x), float(y), heading))
            p = doors(obs.rgb, obs.depth_m, obs.pose)
            assert p in (0.0, 1.0)
            seen += p == 1.0
    assert seen >= 1

    # facing a direction with no door cell within reach of the depth points
    mask = (td.door_ids >= 0).astype(np.uint8)
    mask = cv2.dilate(mask, np.ones((5, 5), np.uint8)).astype(bool)  # the classifier's 2-cell margin
    dr, dc = np.nonzero(mask)
    door_xy = td.grid.cell_center_m(dr, dc)
    reach = CAM.max_depth_m / math.cos(math.radians(CAM.hfov_deg / 2)) + 0.2  # farthest floor point
    half = CAM.hfov_deg / 2 + 10.0
    found = 0
    for i in rng.permutation(len(rows))[:400]:
        x, y = xy[i]
        rel = door_xy - (x, y)
        d = np.hypot(rel[:, 0], rel[:, 1])
        ang = np.degrees(np.arctan2(rel[:, 1], rel[:, 0]))
        for heading in range(0, 360, 30):
            off = np.abs((ang - heading + 180.0) % 360.0 - 180.0)
            if ((d <= reach) & (off <= half)).any() or (d <= 0.5).any():
                continue
            obs = sim.reset(Pose(float(x), float(y), float(heading)))
            assert doors(obs.rgb, obs.depth_m, obs.pose) == 0.0
            found += 1
            break
        if found >= 3:
            break
    assert found >= 3, "too few poses without a door in view in this house"
    # no valid depth: 0
    assert doors(None, np.zeros((H, W), np.float32), Pose(0.0, 0.0, 0.0)) == 0.0


@pytest.mark.parametrize("turns", [11, 0])
def test_look_around_turns_in_place_first_unless_the_goal_is_seen(house, episodes, turns):
    """The first `look_around_turns` actions turn left in place (the agent stays on its
    cell and sees all around), unless the goal shows up on the map, which ends the turning;
    then the strategy drives. With 0 the strategy acts from the first step."""
    _, eps = episodes
    for spec in eps:
        nav = Navigator(NavigatorConfig(strategy="oracle", look_around_turns=turns), OracleDistance(house.gt, house.td.grid))
        sim = gt_sim(house)
        nav.reset(spec.goal)
        obs = sim.reset(Pose(*spec.start))
        modes, actions, poses = [], [], [obs.pose]
        for _ in range(turns + 3):
            a = nav.act(obs)
            modes.append(nav.mode)
            actions.append(a)
            if a == STOP:
                break
            obs = sim.step(a)
            poses.append(obs.pose)
        looking = [m == "look around" for m in modes]
        k = looking.index(False) if False in looking else len(looking)
        assert k <= turns and not any(looking[k:])
        assert all(a == TURN_LEFT for a in actions[:k])
        assert all(math.isclose(p.x_m, spec.start[0]) and math.isclose(p.y_m, spec.start[1]) for p in poses[: k + 1])
        if k < turns:  # stopped turning early: the goal is on the map
            assert nav.target_mask().any() and modes[k] in ("target", "stop")
    with pytest.raises(ValueError, match="look_around_turns"):
        NavigatorConfig(look_around_turns=-1)


def test_value_smoothing_reaches_the_goal_choice(house, episodes):
    """With value_smoothing_m the navigator's distance map under the window is the
    prediction smoothed by navigator.agent.distance.smooth_value (sigma in cells), and without it
    the prediction itself; the Oracle keeps the true distance either way."""
    from navigator.agent.distance import smooth_value

    suite, eps = episodes
    short = SuiteConfig(world="small", num_houses=1, episodes_per_house=3, max_steps=16)
    spec = eps[0]
    for strategy, smoothing in (("cf", 0.0), ("cf", 0.5), ("oracle", 0.5)):
        nav = Navigator(NavigatorConfig(strategy=strategy, look_around_turns=2, value_smoothing_m=smoothing),
                        OracleDistance(house.gt, house.td.grid))
        run_episode(nav, gt_sim(house), spec, house.gt, short)
        assert nav.prediction is not None
        r0, c0 = nav.prediction_origin_rc
        n = nav.config.mapper.local_size_cells
        raw = nav.prediction.target_value_m(target_index(spec.goal))
        smoothed = smoothing and strategy != "oracle"
        want = smooth_value(raw, smoothing / nav.config.planner.cell_size_m) if smoothed else raw
        got = nav._value[r0 : r0 + n, c0 : c0 + n]
        assert np.array_equal(np.isinf(got), np.isinf(want)) and np.allclose(got[np.isfinite(got)], want[np.isfinite(want)])
        if smoothed:
            assert not np.allclose(np.where(np.isfinite(raw), raw, 0), np.where(np.isfinite(got), got, 0))


def test_the_distance_map_holds_only_the_latest_windows_prediction(house, episodes):
    """Each prediction clears the window the last one wrote and writes its own: outside the
    current prediction's window the goal's distance is inf and `far` is set, as if the map
    had been cleared whole, across the window's moves (every 25 steps)."""
    suite, eps = episodes
    nav = Navigator(NavigatorConfig(strategy="oracle"), OracleDistance(house.gt, house.td.grid))
    sim = gt_sim(house)
    spec = eps[0]
    nav.reset(spec.goal)
    obs = sim.reset(Pose(*spec.start))
    origins = set()
    n = nav.mapper.config.local_size_cells
    for _ in range(120):
        action = nav.act(obs)
        if nav.prediction is not None:
            r0, c0 = nav.prediction_origin_rc
            origins.add((r0, c0))
            outside = np.ones(nav._value.shape, bool)
            outside[r0 : r0 + n, c0 : c0 + n] = False
            assert np.isinf(nav._value[outside]).all() and nav._far[outside].all()
        if action == STOP:
            break
        obs = sim.step(action)
    assert len(origins) >= 2  # the window moved between predictions

"""The episode measures (navigator/eval/metrics.py) on hand-made episodes, the navigator's
step record (navigator/agent/record.py) filled by a real Navigator, and the episode loop
(navigator/eval/runner.run_episode) driven by a stand-in that has nothing but reset, act
and record."""

from __future__ import annotations

import math
from dataclasses import replace

import numpy as np
import pytest

from datagen.spec import MOVE_FORWARD, STOP, TURN_LEFT
from datagen.world.camera import Pose
from datagen.world.categories import NUM_MAP_CHANNELS, TARGET_CATEGORIES
from datagen.world.simulator import SimConfig, Simulator
from datagen.world.topdown import GridSpec
from navigator.agent.config import NavigatorConfig
from navigator.agent.distance import Prediction
from navigator.agent.navigator import Navigator
from navigator.agent.record import MODES, TIMING_STAGES, StepRecord
from navigator.eval.episodes import EpisodeSpec
from navigator.eval.figures import StepFrame
from navigator.eval.metrics import SPL, DistanceConfusion, Episode, StepTiming, Success
from navigator.eval.oracles import OracleDistance
from navigator.eval.runner import run_episode

PARTITION = (1.0, 2.0, 4.0, 8.0, math.inf)
CELL = 0.1
S = 20  # a hand-made local window of S x S cells of CELL metres, at the world origin
GRID = GridSpec((0.0, 0.0), (S, S), CELL)
ORIGIN = Pose(0.05, 0.05, 0.0)  # the centre of cell (0, 0)


def record(step: int = 0, action: int = TURN_LEFT, **kw) -> StepRecord:
    """A hand-made StepRecord: an empty S x S window at the origin, no prediction."""
    fields = dict(
        step=step, action=action, mode="random", goal_category="chair", goal_rc=None, pose=Pose(0.0, 0.0, 0.0),
        local_map=np.zeros((NUM_MAP_CHANNELS, S, S), bool), local_origin_rc=(0, 0), local_grid=GRID,
        agent_rc=(0.5, 0.5), prediction=None, prediction_origin_rc=(0, 0), prediction_step=-1, goal_distance_m=None,
        target_distance_m=math.inf, door_prob=0.0, collisions=0, timing_ms={},
    )
    return StepRecord(**{**fields, **kw})


def episode(geodesic_m: float = 3.0, gt_m: np.ndarray | None = None, start: Pose = ORIGIN, **kw) -> Episode:
    """An episode in the S x S grid whose chair distance is the x coordinate of the cell (m)."""
    if gt_m is None:
        gt_m = np.broadcast_to((np.arange(S) * CELL).astype(np.float32), (len(TARGET_CATEGORIES), S, S)).copy()
    return Episode(EpisodeSpec(0, 0, "chair", (start.x_m, start.y_m, start.heading_deg), geodesic_m), start, gt_m, GRID, **kw)


# -- Success and SPL ------------------------------------------------------------------------
def walk(measures, poses, stop: bool = True):
    """Feed the measures one MOVE_FORWARD per pose, the last one a STOP (if `stop`)."""
    for i, p in enumerate(poses):
        action = STOP if stop and i == len(poses) - 1 else MOVE_FORWARD
        for m in measures:
            m.update(record(i, action), p)


@pytest.mark.parametrize("x_m, want", [(1.05, True), (0.95, True), (1.15, False), (1.95, False)])
def test_success_is_a_stop_within_the_success_distance(x_m, want):
    s = Success(1.0)
    s.reset(episode())
    walk([s], [Pose(x_m / 2, 0.05, 0.0), Pose(x_m, 0.05, 0.0)])
    assert s.stopped and s.compute() is want
    assert s.final_distance_m == pytest.approx(math.floor(x_m / CELL) * CELL)  # the cell's distance, 1.0 at x = 1.05
    with pytest.raises(RuntimeError, match="after STOP"):
        s.update(record(2, TURN_LEFT), Pose(x_m, 0.05, 0.0))
    # reset starts over
    s.reset(episode())
    assert not s.stopped and not s.compute()


def test_no_success_without_stop_and_none_where_no_goal_is_reachable():
    s = Success(1.0)
    s.reset(episode())
    walk([s], [Pose(0.05, 0.05, 0.0)], stop=False)  # inside the success region, the step limit ends it
    assert not s.stopped and not s.compute() and s.final_distance_m == pytest.approx(0.0)
    gt = np.full((len(TARGET_CATEGORIES), S, S), np.inf, np.float32)
    s.reset(episode(gt_m=gt))
    walk([s], [Pose(0.05, 0.05, 0.0)])
    assert s.stopped and not s.compute() and s.final_distance_m == math.inf
    with pytest.raises(ValueError, match="success_distance_m"):
        Success(0.0)


def test_spl_weights_success_by_the_path_walked():
    s = Success(1.0)
    spl = SPL(s)
    for m in (s, spl):
        m.reset(episode(geodesic_m=1.0, start=Pose(1.95, 0.05, 0.0)))
    # 0.5 m left, 0.5 m up, 1 m left: 2 m walked for a 1 m shortest path, a stop at x = 0.45
    walk([s, spl], [Pose(1.45, 0.05, 0.0), Pose(1.45, 0.55, 0.0), Pose(0.45, 0.55, 0.0)])
    assert spl.path_m == pytest.approx(2.0) and s.compute()
    assert spl.compute() == pytest.approx(0.5)


def test_spl_clips_a_path_shorter_than_the_geodesic():
    """A path shorter than l (the start is inside l's rounding, or the success region is
    reached in a straight line the geodesic bends around) scores 1, not more."""
    s = Success(1.0)
    spl = SPL(s)
    for m in (s, spl):
        m.reset(episode(geodesic_m=3.0, start=Pose(1.45, 0.05, 0.0)))
    walk([s, spl], [Pose(0.95, 0.05, 0.0)])
    assert spl.path_m == pytest.approx(0.5) and spl.compute() == 1.0


def test_spl_is_zero_without_success_and_the_success_at_zero_geodesic():
    s = Success(1.0)
    spl = SPL(s)
    for m in (s, spl):
        m.reset(episode(geodesic_m=3.0, start=Pose(1.95, 0.05, 0.0)))
    walk([s, spl], [Pose(1.75, 0.05, 0.0)])  # stopped 1.7 m away
    assert not s.compute() and spl.compute() == 0.0
    for stop_x, want in ((0.35, 1.0), (1.55, 0.0)):  # l = 0: the start is in the success region
        for m in (s, spl):
            m.reset(episode(geodesic_m=0.0, start=Pose(0.05, 0.05, 0.0)))
        walk([s, spl], [Pose(stop_x, 0.05, 0.0)])
        assert spl.path_m == pytest.approx(stop_x - 0.05) and spl.compute() == want
        assert isinstance(spl.compute(), float)


# -- table I --------------------------------------------------------------------------------
def frontier_map() -> np.ndarray:
    """The left half explored: the frontier is column 9, and B_exp at 0.2 m columns 7..11."""
    m = np.zeros((NUM_MAP_CHANNELS, S, S), bool)
    m[1, :, :10] = True
    return m


def confusion_episode() -> Episode:
    """True distance: 0.5 m (bin 0) on rows 0..9, 3 m (bin 2) on rows 10..18, unreachable
    (the last bin) on row 19, for every target."""
    gt = np.full((len(TARGET_CATEGORIES), S, S), 0.5, np.float32)
    gt[:, 10:19] = 3.0
    gt[:, 19] = np.inf
    return episode(gt_m=np.zeros_like(gt), target_gt_m=gt)


def predicted() -> Prediction:
    """0.5 m (bin 0) everywhere but for the first target, 9 m (the last bin)."""
    v = np.full((len(TARGET_CATEGORIES), S, S), 0.5, np.float32)
    v[0] = 9.0
    return Prediction(PARTITION, v)


def test_distance_confusion_counts_fresh_predictions_on_b_exp():
    conf = DistanceConfusion(len(PARTITION), every_steps=2, frontier_radius_m=0.2)
    conf.reset(confusion_episode())
    p, lm = predicted(), frontier_map()
    fresh = dict(prediction=p, local_map=lm, prediction_step=4)
    conf.update(record(4, **fresh), Pose(0.0, 0.0, 0.0))
    # B_exp: 5 columns x 20 rows, of which 50 cells true bin 0, 45 bin 2, 5 the last bin
    want = np.zeros((5, 5), np.int64)
    want[[0, 2, 4], 4] = (50, 45, 5)  # the first target, predicted far
    want[[0, 2, 4], 0] = (250, 225, 25)  # the other five, predicted near
    np.testing.assert_array_equal(conf.compute(), want)
    # not counted: a prediction of an earlier step, a step off the cadence, a moved window,
    # a map without frontier
    conf.update(record(5, **fresh), Pose(0.0, 0.0, 0.0))
    conf.update(record(7, **{**fresh, "prediction_step": 7}), Pose(0.0, 0.0, 0.0))
    conf.update(record(8, **{**fresh, "prediction_step": 8, "local_origin_rc": (0, 1)}), Pose(0.0, 0.0, 0.0))
    conf.update(record(10, **{**fresh, "prediction_step": 10, "local_map": np.zeros_like(lm)}), Pose(0.0, 0.0, 0.0))
    np.testing.assert_array_equal(conf.compute(), want)
    # counted again at the next step of the cadence
    conf.update(record(12, **{**fresh, "prediction_step": 12}), Pose(0.0, 0.0, 0.0))
    np.testing.assert_array_equal(conf.compute(), 2 * want)
    conf.reset(confusion_episode())
    assert not conf.compute().any()


def test_distance_confusion_reads_the_ground_truth_under_the_window():
    """A window one cell up and right of the house grid's origin reads the GT cells there;
    and target_gt_m, not gt_m, is what it compares with."""
    conf = DistanceConfusion(len(PARTITION), every_steps=1, frontier_radius_m=0.2)
    ep = confusion_episode()
    big = np.full((len(TARGET_CATEGORIES), S + 1, S + 1), 0.5, np.float32)
    big[:, 1:, 1:] = ep.target_gt_m
    conf.reset(replace(ep, target_gt_m=big, gt_m=np.zeros_like(big), grid=GridSpec((0.0, 0.0), (S + 1, S + 1), CELL)))
    moved = GridSpec((CELL, CELL), (S, S), CELL)
    conf.update(record(0, prediction=predicted(), local_map=frontier_map(), prediction_step=0, local_grid=moved), Pose(0.0, 0.0, 0.0))
    assert conf.compute()[[0, 2, 4], 0].tolist() == [250, 225, 25]


def test_distance_confusion_rejects_a_prediction_of_other_bins():
    conf = DistanceConfusion(4, 1, 0.2)
    conf.reset(confusion_episode())
    with pytest.raises(ValueError, match="bins"):
        conf.update(record(0, prediction=predicted(), local_map=frontier_map(), prediction_step=0), Pose(0.0, 0.0, 0.0))
    with pytest.raises(ValueError, match="every_steps"):
        DistanceConfusion(5, 0, 0.2)


def test_step_timing_sums_the_stages():
    t = StepTiming()
    t.reset(episode())
    t.update(record(0, timing_ms={"semantic mapping": 2.0, "planning": 1.0}), Pose(0.0, 0.0, 0.0))
    t.update(record(1, timing_ms={"semantic mapping": 3.0, "distance prediction": 4.0}), Pose(0.0, 0.0, 0.0))
    got = t.compute()
    assert got == {"semantic mapping": 5.0, "distance prediction": 4.0, "goal selection": 0.0, "planning": 1.0, "steps": 2}
    t.reset(episode())
    assert t.compute() == {**dict.fromkeys(TIMING_STAGES, 0.0), "steps": 0}


# -- the record of a real navigator ---------------------------------------------------------
def gt_sim(house) -> Simulator:
    return Simulator(house.scene, house.td, SimConfig(semantic_mode="gt"), rng=np.random.default_rng(0))


def oracle_nav(house, **kw) -> Navigator:
    return Navigator(NavigatorConfig(strategy="oracle", **kw), OracleDistance(house.gt, house.td.grid))


def test_the_record_describes_a_real_navigator_step(house):
    nav = oracle_nav(house, look_around_turns=3, predict_every_steps=2)
    spec = house.episodes[1]  # a couch, found within the 60 steps
    sim = gt_sim(house)
    nav.reset(spec.goal)
    assert nav.record is None
    obs = sim.reset(Pose(*spec.start))
    seen = set()
    for t in range(60):
        action = nav.act(obs)
        rec = nav.record
        assert rec.step == t and rec.action == action and rec.mode in MODES and rec.goal_category == spec.goal
        assert rec.pose == obs.pose and rec.collisions == nav.collisions
        # the window and the agent in it
        np.testing.assert_array_equal(rec.local_map, nav.mapper.local_map)
        assert not rec.local_map.flags.writeable
        assert rec.local_origin_rc == nav.mapper.local_origin_rc and rec.local_grid == nav.mapper.local_grid
        np.testing.assert_allclose(rec.agent_rc, nav.mapper.agent_local_rc(obs.pose))
        np.testing.assert_allclose(rec.agent_global_rc, nav.mapper.agent_rc(obs.pose))
        # the prediction: made on this step or an earlier one, the goal's distance from it under the window
        assert rec.prediction is nav.prediction and rec.prediction_step == nav.prediction_step <= t
        assert rec.fresh_prediction == (rec.prediction_step == t >= 3)
        if rec.prediction is None:
            assert rec.goal_distance_m is None and rec.prediction_step == -1
        else:
            (r0, c0), n = rec.local_origin_rc, rec.local_map.shape[-1]
            np.testing.assert_array_equal(rec.goal_distance_m, nav._value[r0 : r0 + n, c0 : c0 + n])
        # the goal: the mid-term goal, or the goal category's nearest trusted cell
        if rec.target_mapped:
            target = nav.target_mask()
            assert target[rec.goal_rc]
            d2 = ((np.argwhere(target) - np.array(rec.agent_global_rc)) ** 2).sum(1)
            assert ((np.array(rec.goal_rc) - rec.agent_global_rc) ** 2).sum() == pytest.approx(d2.min())
        else:
            assert rec.goal_rc == nav.goal_rc
            assert (rec.goal_rc is not None) == (rec.mode == "goal")
        if rec.goal_local_rc is not None:
            assert rec.goal_local_rc == (rec.goal_rc[0] - rec.local_origin_rc[0], rec.goal_rc[1] - rec.local_origin_rc[1])
        # timing: the four stages, prediction only where the network ran
        assert tuple(rec.timing_ms) == TIMING_STAGES and all(v >= 0 for v in rec.timing_ms.values())
        assert rec.timing_ms["semantic mapping"] > 0
        assert (rec.timing_ms["distance prediction"] > 0) == rec.fresh_prediction
        with pytest.raises(TypeError):
            rec.timing_ms["planning"] = 0.0
        seen.add(rec.mode)
        if action == STOP:
            break
        obs = sim.step(action)
    assert {"look around", "goal", "target"} <= seen
    nav.reset(spec.goal)
    assert nav.record is None


# -- the episode loop reads nothing but the record -------------------------------------------
class Capture:
    """reset / act / record of a real navigator, keeping a copy of every record."""

    def __init__(self, nav: Navigator):
        self._nav, self.records = nav, []

    def reset(self, goal: str) -> None:
        self._nav.reset(goal)
        self.records = []

    def act(self, obs) -> int:
        action = self._nav.act(obs)
        r = self._nav.record
        dist = None if r.goal_distance_m is None else r.goal_distance_m.copy()
        self.records.append(replace(r, local_map=r.local_map.copy(), goal_distance_m=dist))
        return action

    @property
    def record(self) -> StepRecord | None:
        return self._nav.record


class Replay:
    """A navigator stand-in with nothing but reset, act and record: it replays records."""

    __slots__ = ("_records", "_i", "record")

    def __init__(self, records: list[StepRecord]):
        self._records = records

    def reset(self, goal: str) -> None:
        self._i, self.record = 0, None

    def act(self, obs) -> int:
        self.record = self._records[self._i]
        self._i += 1
        return self.record.action


def loop(nav, house, spec, conf_every: int = 1):
    conf, timing, frames = DistanceConfusion(len(PARTITION), conf_every, 1.0), StepTiming(), []
    suite = replace(house.suite, max_steps=150)
    rec = run_episode(nav, gt_sim(house), spec, house.gt, suite, confusion=conf, frames=frames, timing=timing)
    rec.pop("seconds")
    return rec, conf.compute(), timing.compute(), frames


def test_run_episode_runs_on_reset_act_and_record_alone(house):
    """A stand-in that replays a real navigator's records gives the same episode record,
    table I counts, table IV sums and figure frames as the navigator itself."""
    spec = house.episodes[2]
    real = Capture(oracle_nav(house, look_around_turns=2))
    want = loop(real, house, spec)
    assert want[0]["steps"] == len(real.records) and want[1].sum() > 0 and want[2]["steps"] == len(real.records)
    got = loop(Replay(real.records), house, spec)
    assert got[0] == want[0] and got[2] == want[2]
    np.testing.assert_array_equal(got[1], want[1])
    assert len(got[3]) == len(want[3]) == len(real.records)
    for a, b in zip(got[3], want[3], strict=True):
        assert isinstance(a, StepFrame) and a.title == b.title and a.goal_rc == b.goal_rc and a.step == b.step
        np.testing.assert_array_equal(a.local_map, b.local_map)
        np.testing.assert_array_equal(a.path_rc, b.path_rc)
    # a navigator whose record does not describe the action it returned is refused
    with pytest.raises(RuntimeError, match="record"):
        loop(Lagging(real.records), house, spec)


class Lagging(Replay):
    """Returns another action than its record's."""

    __slots__ = ()

    def act(self, obs) -> int:
        return TURN_LEFT if super().act(obs) != TURN_LEFT else MOVE_FORWARD

"""Stall detection (navigator/agent/stall.py) and how the navigator uses it: a baseline
(FrontierExp or RandomExp) for `fallback_steps` when the explored area stops growing."""

from __future__ import annotations

import numpy as np
import pytest

from datagen.explore.exploration import CLOCKWISE_CORNERS, ExplorationObs, RandomExp
from datagen.world.camera import Pose
from datagen.world.simulator import SimConfig, Simulator
from navigator.agent.config import NavigatorConfig
from navigator.agent.navigator import Navigator
from navigator.agent.stall import StallConfig, StallMonitor
from navigator.eval.oracles import OracleDistance

CELL_M = 0.05
CELLS_PER_M2 = round(1 / CELL_M**2)  # 400


def run_counts(monitor: StallMonitor, counts) -> list[bool]:
    return [monitor.stalled(step, n) for step, n in enumerate(counts)]


def test_window_of_zero_is_off_and_never_stalls():
    m = StallMonitor(StallConfig(window_steps=0), CELL_M)
    assert not any(run_counts(m, [100] * 300)) and m.trigger_steps == []


def test_the_default_is_the_validated_setting():
    """50 strategy steps, 1 m^2, 50 steps of FrontierExp (chosen on 270 validation episodes)."""
    assert StallConfig() == StallConfig(window_steps=50, min_gain_m2=1.0, fallback_steps=50, fallback="frontier")


def test_growth_of_the_minimum_gain_is_no_stall():
    """1 m^2 (400 cells of 5 cm) per 10 steps, exactly the minimum: never a stall."""
    m = StallMonitor(StallConfig(window_steps=10, min_gain_m2=1.0), CELL_M)
    assert m.min_gain_cells == pytest.approx(CELLS_PER_M2)
    counts = [1000 + 40 * k for k in range(200)]  # 400 cells per 10 steps
    assert not any(run_counts(m, counts))


def test_flat_area_triggers_after_a_full_window_then_falls_back():
    """Flat counts: the stall is seen at step 10 (counts of steps 0..10 span 10 steps), then
    steps 10..14 are fallback steps (5), and the next stall needs a fresh window of 10
    steps from step 15: it comes at step 25."""
    m = StallMonitor(StallConfig(window_steps=10, min_gain_m2=1.0, fallback_steps=5), CELL_M)
    out = run_counts(m, [500] * 40)
    assert [s for s, v in enumerate(out) if v] == [10, 11, 12, 13, 14, 25, 26, 27, 28, 29]
    assert m.trigger_steps == [10, 25] and m.fallback_until == 30


def test_a_gain_just_under_the_minimum_stalls():
    m = StallMonitor(StallConfig(window_steps=4, min_gain_m2=1.0, fallback_steps=1), CELL_M)
    counts = [0, 100, 200, 300, 399]  # 399 cells in 4 steps
    assert run_counts(m, counts) == [False, False, False, False, True]
    m.reset()
    assert run_counts(m, [0, 100, 200, 300, 400]) == [False] * 5


def test_the_window_slides():
    """Growth early in the history does not hide a later flat stretch."""
    m = StallMonitor(StallConfig(window_steps=5, min_gain_m2=1.0, fallback_steps=2), CELL_M)
    counts = [0, 2000, 4000, 4000, 4000, 4000, 4000, 4000]
    out = run_counts(m, counts)
    # steps 2..7 are flat: the window of step 7 (steps 2..7) gains 0
    assert out == [False] * 7 + [True]


@pytest.mark.parametrize("kwargs, name", [
    (dict(window_steps=-1), "window_steps"),
    (dict(min_gain_m2=-0.5), "min_gain_m2"),
    (dict(fallback_steps=0), "fallback_steps"),
    (dict(fallback="walls"), "fallback"),
])
def test_bad_config_names_the_field(kwargs, name):
    with pytest.raises(ValueError, match=name):
        StallConfig(**kwargs)
    with pytest.raises(ValueError, match="cell_size_m"):
        StallMonitor(StallConfig(), 0.0)


def test_random_exp_switch_corner_goes_clockwise():
    r = RandomExp()
    r.reset((40, 40), np.random.default_rng(3))
    first = r.corner_index
    obs = ExplorationObs(obstacle=np.zeros((40, 40), bool), explored=np.ones((40, 40), bool), agent_rc=(20.5, 20.5),
                         heading_deg=0.0, step=7)
    r.switch_corner(7)
    assert r.corner_index == (first + 1) % 4 and r.switch_steps == [7]
    sr, sc = CLOCKWISE_CORNERS[r.corner_index]
    assert r.corner_rc(obs) == (sr * 39, sc * 39)


# -- in the navigator ------------------------------------------------------------------------
def drive(house, spec, config: NavigatorConfig, steps: int):
    """Modes, actions and the RandomExp corner switches of `steps` steps of the Oracle's
    strategy code with `config` (no STOP before `steps` unless the goal is reached)."""
    nav = Navigator(config, OracleDistance(house.gt, house.td.grid))
    sim = Simulator(house.scene, house.td, SimConfig(semantic_mode="gt"), rng=np.random.default_rng(0))
    nav.reset(spec.goal)
    obs = sim.reset(Pose(*spec.start))
    modes, path = [], []
    for _ in range(steps):
        path.append(obs.pose)
        a = nav.act(obs)
        modes.append(nav.mode)
        if a == 0:
            break
        obs = sim.step(a)
    return nav, modes, path


@pytest.mark.parametrize("fallback", ["frontier", "random"])
def test_navigator_falls_back_to_a_baseline_on_a_stall(house, fallback):
    """An impossible minimum gain makes every window a stall: the first comes one window
    after the look-around and lasts fallback_steps steps in mode "stalled", driven by the
    baseline (RandomExp switched to its next corner at once; FrontierExp with a new goal,
    away from the whole path so far), and the strategy acts again in between."""
    spec = next(e for e in house.episodes if e.geodesic_m > 3.0)
    turns, window, fallback_steps = 3, 6, 4
    cfg = NavigatorConfig(strategy="oracle", look_around_turns=turns,
                          stall=StallConfig(window_steps=window, min_gain_m2=1e6, fallback_steps=fallback_steps, fallback=fallback))
    nav, modes, path = drive(house, spec, cfg, 40)
    if "target" in modes or "stop" in modes:  # the goal was seen: only the steps before count
        modes = modes[: min(modes.index(m) for m in ("target", "stop") if m in modes)]
    assert len(modes) >= turns + 2 * (window + fallback_steps) + 1, "the goal showed up too early for this test"
    first = turns + window  # strategy steps turns .. turns + window give window + 1 counts
    assert nav.stall.trigger_steps[:2] == [first, first + window + fallback_steps]
    stalled = [s for s, m in enumerate(modes) if m == "stalled"]
    want = [s for t in nav.stall.trigger_steps for s in range(t, t + fallback_steps) if s < len(modes)]
    assert stalled == want
    assert all(modes[s] in ("goal", "random") for s in range(turns, first))
    if fallback == "random":
        assert set(nav.stall.trigger_steps) <= set(nav.random.switch_steps)
    else:
        # every position of the path from the look-around on is visited, not only the fallback's
        rcs = [nav.mapper.agent_rc(p) for p in path[turns:len(modes)]]
        assert all(nav.frontier.visited[int(r), int(c)] for r, c in rcs)
        assert nav.frontier.goal_rc is not None


def test_navigator_without_stall_never_falls_back(house):
    spec = house.episodes[0]
    for stall in (StallConfig(window_steps=0), StallConfig(window_steps=6, min_gain_m2=0.0)):
        nav, modes, _ = drive(house, spec, NavigatorConfig(strategy="oracle", look_around_turns=3, stall=stall), 30)
        assert "stalled" not in modes and nav.stall.trigger_steps == []

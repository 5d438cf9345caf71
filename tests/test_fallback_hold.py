"""NavigatorConfig.fallback_hold_steps (issue 20): once every candidate reads far, the
random fallback keeps the agent for that many more steps before a prediction may set a mid-term
goal again; 0 (the default) re-chooses at the next prediction."""

from __future__ import annotations

import numpy as np
import pytest

from datagen.world.camera import Pose
from datagen.world.simulator import SimConfig, Simulator
from navigator.agent.config import NavigatorConfig
from navigator.agent.distance import Prediction
from navigator.agent.navigator import Navigator
from navigator.eval.oracles import OracleDistance
from navigator.eval.records import comparable, differences


class FarFirst:
    """The true distance, except that the first `far_calls` predictions read far everywhere."""

    def __init__(self, inner: OracleDistance, far_calls: int):
        self.inner, self.partition_m, self.far_calls, self.calls = inner, inner.partition_m, far_calls, []

    def predict(self, local_map, local_grid):
        p = self.inner.predict(local_map, local_grid)
        self.calls.append(None)
        if len(self.calls) <= self.far_calls:
            return Prediction(self.partition_m, np.full_like(p.value_m, np.inf))
        return p


def drive(house, spec, hold: int, steps: int, turns: int = 3):
    src = FarFirst(OracleDistance(house.gt, house.td.grid), far_calls=1)
    nav = Navigator(NavigatorConfig(strategy="cf", look_around_turns=turns, fallback_hold_steps=hold), src)
    sim = Simulator(house.scene, house.td, SimConfig(semantic_mode="gt"), rng=np.random.default_rng(0))
    nav.reset(spec.goal)
    obs = sim.reset(Pose(*spec.start))
    modes, calls = [], []
    for _ in range(steps):
        a = nav.act(obs)
        modes.append(nav.mode)
        calls.append(len(src.calls))
        if a == 0:
            break
        obs = sim.step(a)
    return modes, calls


@pytest.mark.parametrize("hold", [0, 1, 6])
def test_the_fallback_holds_for_the_set_steps_then_a_prediction_sets_a_goal(house, hold):
    spec = max(house.episodes, key=lambda e: e.geodesic_m)
    turns = 3
    modes, calls = drive(house, spec, hold, turns + hold + 4, turns)
    assert "target" not in modes[: turns + hold + 2] and "stop" not in modes, "the goal showed up too early for this test"
    first = turns  # the first strategy step: its prediction reads far everywhere
    held = 1 + hold  # the step that fell back, then the hold
    assert modes[first: first + held] == ["random"] * held
    assert modes[first + held] == "goal"  # the next prediction (the true distance) sets a goal
    # no prediction is made while the fallback holds: the second comes when the hold ends
    assert calls[first: first + held] == [1] * held and calls[first + held] == 2


def test_the_setting_is_checked_and_zero_changes_no_run_identity():
    for bad in (-1, 2.5):
        with pytest.raises(ValueError, match="fallback_hold_steps"):
            NavigatorConfig(fallback_hold_steps=bad)
    old = {"settings": {"methods": ["Ours-CF"], "navigator": {"strategy": "cf"}}}
    zero = {"settings": {"methods": ["Ours-CF"], "navigator": {"strategy": "cf", "fallback_hold_steps": 0}}}
    held = {"settings": {"methods": ["Ours-CF"], "navigator": {"strategy": "cf", "fallback_hold_steps": 25}}}
    assert differences(comparable(old), comparable(zero)) == []
    assert differences(comparable(old), comparable(held)) != []

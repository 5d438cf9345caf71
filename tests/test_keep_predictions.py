"""NavigatorConfig.keep_predictions (issue 20): each cell keeps its latest prediction after
the local window has moved off it; without it only the last prediction's window has values."""

from __future__ import annotations

from dataclasses import replace

import numpy as np
import pytest

from datagen.explore.mapper import MapperConfig
from datagen.world.camera import Pose
from datagen.world.simulator import SimConfig, Simulator
from navigator.agent.config import NavigatorConfig
from navigator.agent.distance import Prediction
from navigator.agent.navigator import Navigator
from navigator.eval.records import comparable, differences


class Numbered:
    """Prediction k (1, 2, ...) reads k metres everywhere: a cell's value names the call
    that wrote it."""

    partition_m = (1.0, 2.0, 4.0, 8.0, np.inf)

    def __init__(self):
        self.calls = 0

    def predict(self, local_map, local_grid):
        self.calls += 1
        return Prediction(self.partition_m, np.full(local_map.shape[-2:], float(self.calls), np.float32)[None].repeat(6, 0))


def drive(house, keep: bool, steps: int = 60):
    src = Numbered()
    # the window re-centres on the agent every 5 steps (25 in the suites), so that it moves often
    cfg = NavigatorConfig(strategy="cf", look_around_turns=0, keep_predictions=keep, value_smoothing_m=0.0,
                          mapper=replace(MapperConfig(), recenter_every_steps=5))
    nav = Navigator(cfg, src)
    spec = max(house.episodes, key=lambda e: e.geodesic_m)
    sim = Simulator(house.scene, house.td, SimConfig(semantic_mode="gt"), rng=np.random.default_rng(0))
    nav.reset(spec.goal)
    obs = sim.reset(Pose(*spec.start))
    windows = []  # (call, origin) of every prediction, in order
    for _ in range(steps):
        a = nav.act(obs)
        if src.calls > len(windows):
            windows.append((src.calls, nav.prediction_origin_rc))
        if a == 0:
            break
        obs = sim.step(a)
    return nav, windows


@pytest.mark.parametrize("keep", [False, True])
def test_cells_outside_the_window_keep_their_latest_prediction_only_when_kept(house, keep):
    nav, windows = drive(house, keep)
    assert len({o for _, o in windows}) >= 3, "the window never moved: no test"
    n = nav.config.mapper.local_size_cells
    want = np.full(nav._value.shape, np.inf, np.float32)
    for call, (r0, c0) in windows if keep else windows[-1:]:
        want[r0 : r0 + n, c0 : c0 + n] = call  # painted in order: the latest prediction wins
    np.testing.assert_array_equal(nav._value, want)
    np.testing.assert_array_equal(nav._far, ~(want < 8.0))  # the last bin, [8 m, inf), and no value: far
    r0, c0 = windows[-1][1]
    outside = np.ones(want.shape, bool)
    outside[r0 : r0 + n, c0 : c0 + n] = False
    assert np.isfinite(nav._value[outside]).any() == keep


def test_the_setting_is_checked_and_false_changes_no_run_identity():
    with pytest.raises(ValueError, match="keep_predictions"):
        NavigatorConfig(keep_predictions=1)
    old = {"settings": {"methods": ["Ours-CF"], "navigator": {"strategy": "cf"}}}
    off = {"settings": {"methods": ["Ours-CF"], "navigator": {"strategy": "cf", "keep_predictions": False}}}
    on = {"settings": {"methods": ["Ours-CF"], "navigator": {"strategy": "cf", "keep_predictions": True}}}
    assert differences(comparable(old), comparable(off)) == []
    assert differences(comparable(old), comparable(on)) != []
    # a run without a distance row gives the same records either way
    base_on = {"settings": {"methods": ["RandomExp"], "navigator": {"strategy": "cf", "keep_predictions": True}}}
    base_old = {"settings": {"methods": ["RandomExp"], "navigator": {"strategy": "cf"}}}
    assert differences(comparable(base_old), comparable(base_on)) == []

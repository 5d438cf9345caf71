"""NavigatorConfig.far_value_m (issue 20): a cell is far also when its distance value (after
the smoothing; the Oracle's true one) is at least far_value_m, so that a weak "nearer"
reading does not set a mid-term goal; None (the default) keeps the bin rule alone."""

from __future__ import annotations

import json
import math

import numpy as np
import pytest
import yaml

from datagen.world.camera import Pose
from datagen.world.categories import target_index
from datagen.world.simulator import SimConfig, Simulator
from navigator.agent.config import NavigatorConfig
from navigator.agent.navigator import Navigator
from navigator.eval.evaluate import main
from navigator.eval.oracles import OracleDistance
from navigator.eval.records import comparable, differences


def first_strategy_step(house, spec, far_value_m: float | None, turns: int = 2):
    """The navigator (the Oracle's true distance, strategy cf) at the first step after its
    look-around that made a prediction; None when a goal was seen before that."""
    src = OracleDistance(house.gt, house.td.grid)
    nav = Navigator(NavigatorConfig(strategy="oracle", look_around_turns=turns, far_value_m=far_value_m), src)
    sim = Simulator(house.scene, house.td, SimConfig(semantic_mode="gt"), rng=np.random.default_rng(0))
    nav.reset(spec.goal)
    obs = sim.reset(Pose(*spec.start))
    for _ in range(turns + 1):
        a = nav.act(obs)
        if nav.prediction is not None:
            return nav
        if a == 0:
            return None
        obs = sim.step(a)
    return None


def test_the_setting_is_checked_and_an_unset_one_changes_no_run_identity():
    for bad in (0.0, -1.0, math.inf, math.nan):
        with pytest.raises(ValueError, match="far_value_m"):
            NavigatorConfig(far_value_m=bad)
    assert NavigatorConfig(far_value_m=6.0).far_value_m == 6.0
    old = {"settings": {"methods": ["Ours-CF"], "navigator": {"strategy": "cf"}}}
    unset = {"settings": {"methods": ["Ours-CF"], "navigator": {"strategy": "cf", "far_value_m": None}}}
    set_ = {"settings": {"methods": ["Ours-CF"], "navigator": {"strategy": "cf", "far_value_m": 6.0}}}
    assert differences(comparable(old), comparable(unset)) == []
    assert differences(comparable(old), comparable(set_)) == ["settings.navigator.far_value_m: '(absent)' -> 6.0"]


def test_far_is_the_bin_rule_or_a_value_at_least_the_threshold(house):
    checked = 0
    for spec in house.episodes:
        plain = first_strategy_step(house, spec, None)
        if plain is None:
            continue
        nav = first_strategy_step(house, spec, 3.0)
        r0, c0 = nav.prediction_origin_rc
        n = nav.config.mapper.local_size_cells
        t = target_index(spec.goal)
        value = nav.prediction.target_value_m(t)  # the Oracle's value is not smoothed
        far = nav._far[r0 : r0 + n, c0 : c0 + n]
        # the true distance's own bin rule: 8 m and more is far
        assert np.array_equal(far, nav.prediction.target_far(t) | (value >= 3.0))
        assert np.array_equal(plain._far[r0 : r0 + n, c0 : c0 + n], value >= 8.0)
        # cells from 3 m to 8 m are far only with the setting
        between = np.isfinite(value) & (value >= 3.0) & (value < 8.0)
        assert between.any() and far[between].all() and not plain._far[r0 : r0 + n, c0 : c0 + n][between].any()
        checked += 1
    assert checked >= 1


def test_a_goal_is_set_only_on_a_cell_nearer_than_the_threshold(house):
    flipped = 0
    for spec in house.episodes:
        plain = first_strategy_step(house, spec, None)
        if plain is None or plain.mode != "goal":
            continue
        nav = first_strategy_step(house, spec, 0.05)
        t = target_index(spec.goal)
        if nav.mode == "goal":  # only a cell of (almost) 0 m: the floor under the goal object itself
            assert nav._value[nav.goal_rc] < 0.05 and not nav._far[nav.goal_rc]
        else:
            assert nav.mode == "random" and nav.goal_rc is None
            flipped += 1
        assert plain._value[plain.goal_rc] >= 0.05 or nav.mode == "goal"
        assert np.isfinite(nav.prediction.target_value_m(t)).any()
    assert flipped >= 1


def test_the_evaluator_takes_the_setting_the_stall_fallback_and_the_tie(tmp_path, capsys):
    out = tmp_path / "run"
    main(["--out", str(out), "--world", "small", "--houses", "1", "--episodes-per-house", "1", "--max-steps", "5",
          "--methods", "RandomExp", "--figures", "0", "--workers", "1", "--far-value-m", "6", "--stall-fallback", "random",
          "--goal-tie-m", "0.2", "--goal-done-radius-m", "2"])
    saved = yaml.safe_load((out / "config.yaml").read_text())
    assert saved["far_value_m"] == 6.0 and saved["stall_fallback"] == "random" and saved["goal_tie_m"] == 0.2
    assert saved["goal_done_radius_m"] == 2.0
    run = json.loads((out / "records.jsonl").read_text().splitlines()[0])
    nav = run["identity"]["settings"]["navigator"]
    assert nav["far_value_m"] == 6.0 and nav["stall"]["fallback"] == "random" and nav["goal_tie_m"] == 0.2 and nav["goal_done_radius_m"] == 2.0
    for argv, named in [(["--far-value-m", "0"], "far_value_m"), (["--stall-fallback", "corner"], "corner"),
                          (["--goal-tie-m", "-1"], "goal_tie_m = -1.0")]:
        with pytest.raises(SystemExit) as e:
            main(["--out", str(tmp_path / "bad"), "--world", "small", "--houses", "1", "--methods", "RandomExp", *argv])
        assert e.value.code != 0 and named in capsys.readouterr().err
        assert not (tmp_path / "bad").exists()

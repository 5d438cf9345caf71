"""The world's name, threaded through the stages: a store records the world of its houses
(DataGenConfig.world, `distnav data --world`) and refuses a resume with another; a suite
(SuiteConfig.world, `distnav eval --world`) draws its episodes and runs them on that
world's houses, and its runs neither resume nor merge into runs of another world; an
unknown name is refused everywhere with the known ones named. A preset is registered for
the tests (6-8 rooms), so the checks do not depend on which presets the project ships."""

from __future__ import annotations

import dataclasses

import numpy as np
import pytest
import yaml

from datagen.dataset.generate import DataGenConfig, config_path, ground_truth, run
from datagen.dataset.store import open_store
from datagen.explore.mapper import MapperConfig
from datagen.world import worlds
from datagen.world.houses import HouseConfig, generate_house_with_topdown, house_seed
from datagen.world.layout import PlanConfig
from navigator import cli
from navigator.eval import runner
from navigator.eval.episodes import SuiteConfig, load_house, make_episodes
from navigator.eval.evaluate import evaluate
from navigator.eval.merge import MergeError, check_mergeable, load_run
from navigator.eval.records import RECORDS_FILE, read_records
from navigator.eval.rundir import OutDirConflict
from navigator.eval.runner import EvalConfig

PRESET = "six_to_eight"
SIX_TO_EIGHT = HouseConfig(plan=PlanConfig(min_rooms=6, max_rooms=8))


@pytest.fixture
def preset(monkeypatch):
    """The preset registered for one test (the registry is one dict, read wherever a world is named)."""
    monkeypatch.setitem(worlds.WORLDS, PRESET, SIX_TO_EIGHT)
    return PRESET


def test_unknown_world_names_are_refused_naming_the_known_ones(tmp_path, capsys):
    with pytest.raises(ValueError, match=r"unknown world 'mp4d'; expected one of \['small'"):
        worlds.world_config("mp4d")
    with pytest.raises(ValueError, match=r"unknown world 'mp4d'.*\['small'"):
        DataGenConfig(world="mp4d")
    with pytest.raises(ValueError, match=r"unknown world 'mp4d' \(--world\).*\['small'"):
        SuiteConfig(world="mp4d")
    for argv in (["data", "--out", str(tmp_path / "s.zarr")], ["eval", "--methods", "RandomExp", "--out", str(tmp_path / "e")],
                 ["draw", "--out", str(tmp_path / "d")], ["bench", "world", "--out", str(tmp_path / "b")],
                 ["stats", "--out", str(tmp_path / "st")]):
        with pytest.raises(SystemExit) as e:
            cli.main([*argv, "--world", "mp4d"])
        assert e.value.code == 2
        err = capsys.readouterr().err
        assert "unknown world 'mp4d'" in err and "'small'" in err, argv
    assert list(tmp_path.iterdir()) == []  # refused before anything was written


def test_scans_take_no_world(tmp_path, preset):
    """A scan store's houses are the scans: a world name there would record what it is not."""
    with pytest.raises(ValueError, match=r"with scenes_dir \(.*\) leave it at 'mp3d', got 'six_to_eight'"):
        DataGenConfig(world=preset, scenes_dir=str(tmp_path))


def test_a_store_records_its_world_and_holds_that_worlds_houses(tmp_path, preset, capsys):
    out = tmp_path / "s.zarr"
    cli.main(["data", "--world", preset, "--out", str(out), "--workers", "1", "--num-shards", "1", "--episodes-per-shard", "1",
              "--steps-per-episode", "8", "--sample-every-steps", "8"])
    capsys.readouterr()
    assert yaml.safe_load(config_path(out).read_text())["world"] == preset
    root = open_store(out)
    cfg = DataGenConfig(**root.attrs["config"])
    assert cfg.world == preset and dataclasses.asdict(cfg) == root.attrs["config"]
    seed = house_seed("train", 0)
    assert set(root["house"][...].tolist()) == {seed}
    scene, td = generate_house_with_topdown(seed, SIX_TO_EIGHT)
    assert 6 <= len(scene.rooms) <= 8
    stored = root["gt"][str(seed)]
    assert tuple(stored.attrs["origin_xy_m"]) == td.grid.origin_xy_m
    np.testing.assert_array_equal(stored[...], ground_truth(cfg, scene, td, MapperConfig()).astype(np.float16))
    small = generate_house_with_topdown(seed, worlds.world_config("small"))[1]
    assert small.grid != td.grid  # another house: the small world's house 0 is not this one

    # a resume with another world is refused by the store's config check, the store untouched
    complete = root["complete"][...].copy()
    with pytest.raises(ValueError, match=r"another config \(differs in \['world'\]\)"):
        run(out, dataclasses.replace(cfg, world="small"), workers=1, progress=False)
    root = open_store(out)
    assert root.attrs["config"]["world"] == preset and np.array_equal(root["complete"][...], complete)


def tiny_eval(out, world: str) -> EvalConfig:
    suite = SuiteConfig(world=world, split="val", first_house=3, num_houses=1, episodes_per_house=2, max_steps=6)
    return EvalConfig(export="none", out=str(out), suite=suite, methods=("RandomExp",), semantics=("gt",), figures=0, workers=1)


def test_a_suite_runs_on_its_worlds_houses_and_keeps_apart_from_other_worlds(tmp_path, preset, monkeypatch):
    seed = house_seed("val", 3)  # 6 rooms in the preset, 4 in the small world (houses within both ranges coincide)
    scene, td = generate_house_with_topdown(seed, SIX_TO_EIGHT)
    assert len(scene.rooms) != len(generate_house_with_topdown(seed)[0].rooms)
    episodes = make_episodes(tiny_eval(tmp_path, preset).suite)
    assert [e.house_seed for e in episodes] == [seed, seed] and [e.episode_id for e in episodes] == [seed * 100, seed * 100 + 1]
    assert episodes != make_episodes(tiny_eval(tmp_path, "small").suite)  # another house, other start poses
    for e in episodes:  # starts on this house's traversable floor, l from its ground truth
        r, c = td.grid.cell_index(np.array(e.start[:2]))
        assert td.traversable[r, c]
    gt = load_house(seed, preset)[2]
    assert gt.shape[1:] == td.grid.shape

    loaded = []
    real = runner.load_suite_house
    monkeypatch.setattr(runner, "load_suite_house", lambda suite, key: loaded.append((key, suite.world)) or real(suite, key))
    evaluate(tiny_eval(tmp_path / "preset", preset), progress=False)
    assert loaded == [(seed, preset)]  # the evaluator's house is the suite's world's
    identity = read_records(tmp_path / "preset" / RECORDS_FILE).identity
    assert identity["settings"]["suite"]["world"] == preset
    evaluate(tiny_eval(tmp_path / "small", "small"), progress=False)

    # same houses, same episode ids: only the settings tell the runs apart, and they do
    with pytest.raises(OutDirConflict, match=r"settings\.suite\.world: 'six_to_eight' -> 'small'"):
        evaluate(tiny_eval(tmp_path / "preset", "small"), progress=False)
    with pytest.raises(MergeError, match=r"differ in more than their houses.*settings\.suite\.world: 'six_to_eight' -> 'small'"):
        check_mergeable([load_run(tmp_path / "preset"), load_run(tmp_path / "small")])


def test_data_and_evaluation_use_the_worlds_global_map(tmp_path, monkeypatch):
    """HouseConfig.global_map_cells sizes the agent's global map in data generation and in
    the evaluator's navigator alike; a navigator configured larger keeps its own."""
    wide = dataclasses.replace(SIX_TO_EIGHT, name="wide", global_map_cells=720)
    monkeypatch.setitem(worlds.WORLDS, "wide", wide)
    from datagen.dataset import generate

    sizes = []
    real = generate.SemanticMapper
    monkeypatch.setattr(generate, "SemanticMapper", lambda cfg: sizes.append(cfg.global_size_cells) or real(cfg))
    cfg = DataGenConfig(world="wide", num_shards=1, episodes_per_shard=1, steps_per_episode=8, sample_every_steps=8)
    res = generate.generate_shard(cfg, 0)
    assert sizes == [720] and res.samples["maps"].shape[0] == 1

    ncfg = runner.NavigatorConfig()
    assert runner.world_navigator(ncfg, "wide").mapper.global_size_cells == 720
    assert runner.world_navigator(ncfg, "small") == ncfg  # the paper's 480
    big = dataclasses.replace(ncfg, mapper=dataclasses.replace(ncfg.mapper, global_size_cells=1000))
    assert runner.world_navigator(big, "wide") == big
    built = []
    real_nav = runner.Navigator
    monkeypatch.setattr(runner, "Navigator", lambda c, *a: built.append(c.mapper.global_size_cells) or real_nav(c, *a))
    evaluate(tiny_eval(tmp_path / "wide", "wide"), progress=False)
    assert built == [720]
    with pytest.raises(ValueError, match="global_map_cells must be an int >= the local map's 240"):
        dataclasses.replace(SIX_TO_EIGHT, global_map_cells=200)

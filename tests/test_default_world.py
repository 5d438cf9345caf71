"""The default world is mp3d (issue 20): every job's houses without --world, the evaluator's
default export trained on it, the small world's YAMLs naming their world, and records
older than the `world` setting still read as the small-world runs they are."""

from __future__ import annotations

import json
from dataclasses import asdict
from pathlib import Path

import pytest
import yaml

from datagen.dataset.generate import DataGenConfig
from datagen.world.worlds import DEFAULT_WORLD, PRE_WORLD_RECORDS, WORLDS
from model.export import load_export
from navigator.eval.episodes import SuiteConfig, load_episodes, make_episodes, save_episodes
from navigator.eval.records import eval_config, run_identity
from navigator.eval.runner import EvalConfig

REPO = Path(__file__).resolve().parents[1]


def yamls(folder: str) -> dict[str, dict]:
    return {p.stem: yaml.safe_load(p.read_text()) or {} for p in sorted((REPO / folder).glob("*.yaml"))}


def store_world(store: str) -> str:
    """The world of the store that a datagen/configs YAML writes to `store`."""
    (cfg,) = [c for c in yamls("datagen/configs").values() if c.get("out") == store]
    return cfg.get("world", DEFAULT_WORLD)


def export_world(export: str) -> str:
    """The world an export was trained on: a tracked export's recorded first store, else the
    store of the training YAML that writes it."""
    config = REPO / export / "config.json"
    if config.is_file():
        stores = json.loads(config.read_text())["provenance"]["stores"]
    else:
        (cfg,) = [c for c in yamls("model/configs").values() if c.get("export_dir") == export]
        stores = cfg["data"]["stores"]
    return store_world(stores[0])


def test_the_default_world_is_mp3d_with_its_own_export():
    assert DEFAULT_WORLD == "mp3d" and DEFAULT_WORLD in WORLDS and PRE_WORLD_RECORDS == "small"
    assert DataGenConfig().world == SuiteConfig().world == EvalConfig().suite.world == DEFAULT_WORLD
    assert EvalConfig().export == "data/exports/mp3d"
    net, cfg = load_export(REPO / EvalConfig().export)  # tracked, and loads with its spec checked
    assert cfg.provenance["stores"] == ["data/datasets/mp3d"] and export_world(EvalConfig().export) == "mp3d"
    # the Makefile's default store, model and suite are the default world's
    make = (REPO / "Makefile").read_text()
    assert "DATA        ?= mp3d" in make and "CONFIG      ?= model/configs/mp3d.yaml" in make and "SUITE       ?= mp3d" in make
    assert yamls("datagen/configs")["mp3d"]["world"] == DEFAULT_WORLD


@pytest.mark.parametrize("name", sorted(yamls("navigator/configs")))
def test_each_named_suite_scores_an_export_of_its_own_world(name):
    """A suite's export was trained on the houses it is scored on (the small world's suites
    name both `world: small` and a small-world export); the ablation's exports come from
    `distnav ablate`, whose default chain is the default world's."""
    cfg = yamls("navigator/configs")[name]
    if cfg.get("scenes_dir") or name == "scans":
        assert "world" not in cfg  # scans take no world
        return
    world, export = cfg.get("world", DEFAULT_WORLD), cfg.get("export", EvalConfig.export)
    assert world in WORLDS
    assert export_world(export) == world, (name, export)


@pytest.mark.parametrize("name", ["default", "demo", "smoke", "extra", "paper"])
def test_the_small_world_stores_name_their_world(name):
    assert yamls("datagen/configs")[name]["world"] == "small"


def test_records_older_than_the_world_setting_read_as_the_small_world(tmp_path):
    """A records identity or an episode list written before worlds had names (no `world` in
    the suite) is a small-world run, whatever DEFAULT_WORLD is now; one that names its world
    keeps it."""
    suite = SuiteConfig(world="small", split="val", num_houses=1, episodes_per_house=1, max_steps=5)
    cfg = EvalConfig(export="data/exports/shipped", out=str(tmp_path / "run"), suite=suite, methods=("RandomExp",),
                     semantics=("detector",), figures=0)
    episodes = make_episodes(suite)
    identity = run_identity(cfg, {}, episodes)
    old = json.loads(json.dumps(identity))
    del old["settings"]["suite"]["world"]
    assert eval_config(old, str(tmp_path / "again"), "old records").suite == suite
    named = json.loads(json.dumps(identity))
    named["settings"]["suite"]["world"] = "mp3d"
    assert eval_config(named, str(tmp_path / "again"), "records").suite.world == "mp3d"
    path = save_episodes(tmp_path / "episodes.json", suite, episodes)
    raw = json.loads(path.read_text())
    del raw["suite"]["world"]
    path.write_text(json.dumps(raw))
    read_suite, read_episodes = load_episodes(path)
    assert read_suite == suite and read_episodes == episodes
    assert asdict(load_episodes(save_episodes(tmp_path / "mp3d.json", SuiteConfig(num_houses=1, episodes_per_house=1),
                                              []))[0])["world"] == "mp3d"

"""`distnav bench nav` (navigator/eval/bench_nav.py) on a tiny export and a short episode:
the per-module times of table IV, with the network predicting every `predict_every` steps."""

from __future__ import annotations

from pathlib import Path

import torch
import yaml

from datagen.world.bins import DEFAULT_PARTITION_M
from model.export import ExportConfig, save_export
from model.network import DistanceUNet, UNetConfig
from navigator.eval import bench_nav


def test_bench_times_the_modules_and_passes_the_prediction_interval(tmp_path, monkeypatch):
    torch.manual_seed(0)
    net = DistanceUNet(UNetConfig(width=4))
    save_export(net.eval(), tmp_path / "tiny", ExportConfig(network=net.config, partition_m=DEFAULT_PARTITION_M))
    seen = []
    run_house = bench_nav.run_house

    def spy(cfg, house_seed, episodes):
        seen.append(cfg.navigator.predict_every_steps)
        return run_house(cfg, house_seed, episodes)

    monkeypatch.setattr(bench_nav, "run_house", spy)
    ms = bench_nav.bench(str(tmp_path / "tiny"), houses=1, threads=1, max_steps=30, world="small", predict_every=3)
    assert seen == [3]
    assert {"semantic mapping", "distance prediction", "goal selection", "planning", "total", "simulator + evaluator"} <= set(ms)
    parts = sum(v for k, v in ms.items() if k not in ("total", "simulator + evaluator"))
    assert all(v >= 0 for v in ms.values()) and abs(ms["total"] - parts) <= 0.05 * ms["total"] + 0.1


def test_the_default_interval_is_the_mp3d_suites():
    suite = yaml.safe_load((Path(__file__).parents[1] / "navigator/configs/mp3d.yaml").read_text())
    assert bench_nav.PREDICT_EVERY_STEPS == suite["predict_every"]

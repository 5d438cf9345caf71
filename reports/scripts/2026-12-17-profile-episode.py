"""Where an evaluator step goes: the longest of the first 4 mp3d val episodes, one method
(random or cf, with the mp3d suite's settings), under cProfile.

    python reports/scripts/2026-12-17-profile-episode.py random|cf
"""

from __future__ import annotations

import cProfile
import pstats
import sys
from dataclasses import replace

import numpy as np
import torch

from datagen.world.simulator import SimConfig, Simulator
from navigator.agent.config import NavigatorConfig
from navigator.agent.distance import ModelDistance
from navigator.agent.navigator import Navigator
from navigator.eval.episodes import SuiteConfig, load_suite_house, make_episodes
from navigator.eval.runner import episode_seed, run_episode, world_navigator


def main(strategy: str) -> None:
    torch.set_num_threads(1)
    suite = SuiteConfig(world="mp3d", split="val", num_houses=4, episodes_per_house=1)
    spec = max(make_episodes(suite), key=lambda e: e.geodesic_m)
    scene, td, gt = load_suite_house(suite, spec.house_seed)
    ncfg = world_navigator(replace(NavigatorConfig(), strategy=strategy, predict_every_steps=4), "mp3d")
    src = ModelDistance.from_export("data/exports/mp3d") if strategy == "cf" else None
    nav = Navigator(ncfg, src)
    sim = Simulator(scene, td, SimConfig(semantic_mode="detector"), rng=np.random.default_rng(episode_seed(spec, strategy)))
    prof = cProfile.Profile()
    prof.enable()
    rec = run_episode(nav, sim, spec, gt, suite)
    prof.disable()
    print(strategy, f"l {spec.geodesic_m:.1f} m", rec["steps"], "steps, success", rec["success"], rec["seconds"], "s")
    pstats.Stats(prof).sort_stats("cumulative").print_stats(35)


if __name__ == "__main__":
    main(sys.argv[1] if len(sys.argv) > 1 else "random")

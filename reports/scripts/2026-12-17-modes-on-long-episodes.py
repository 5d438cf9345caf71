"""Issue 20: what Ours-CF does on the long episodes of mp3d validation houses (l >= 15 m):
the share of its steps per navigator mode, beside the episode's outcome.

    python reports/scripts/2026-12-17-modes-on-long-episodes.py [--houses 60] [--min-l 15] [--most 16] [--far-min-prob P] [--hold N] [--export DIR] [--strategies cf random]
"""

from __future__ import annotations

import argparse
import json
from collections import Counter
from concurrent.futures import ProcessPoolExecutor
from dataclasses import replace

import numpy as np


def run(spec_json: dict, strategy: str, far_min_prob: float | None = None, hold: int = 0, export: str = "data/exports/mp3d") -> dict:
    import torch

    from datagen.world.simulator import SimConfig, Simulator
    from navigator.agent.config import NavigatorConfig
    from navigator.agent.distance import ModelDistance
    from navigator.agent.navigator import Navigator
    from navigator.eval.episodes import EpisodeSpec, SuiteConfig, load_suite_house
    from navigator.eval.runner import episode_seed, run_episode, world_navigator

    torch.set_num_threads(1)
    spec = EpisodeSpec.from_json(spec_json)
    suite = SuiteConfig(world="mp3d", split="val", num_houses=1)
    scene, td, gt = load_suite_house(suite, spec.house_seed)
    ncfg = world_navigator(replace(NavigatorConfig(), strategy=strategy, predict_every_steps=4, far_min_prob=far_min_prob, fallback_hold_steps=hold), "mp3d")
    src = ModelDistance.from_export(export, far_min_prob=far_min_prob) if strategy == "cf" else None
    nav = Navigator(ncfg, src)
    modes: Counter = Counter()
    seen = {"goal": None, "switches": 0}
    act = nav.act

    def counting_act(obs):  # every step's mode, and each new mid-term goal of the model
        a = act(obs)
        modes[nav.record.mode] += 1
        if nav.record.mode == "goal" and nav.goal_rc != seen["goal"]:
            seen["goal"] = nav.goal_rc
            seen["switches"] += 1
        return a

    nav.act = counting_act
    sim = Simulator(scene, td, SimConfig(semantic_mode="detector"), rng=np.random.default_rng(episode_seed(spec, strategy)))
    rec = run_episode(nav, sim, spec, gt, suite)
    return {"episode_id": spec.episode_id, "strategy": strategy, "l": spec.geodesic_m, "success": rec["success"],
            "steps": rec["steps"], "modes": dict(modes), "goal_switches": seen["switches"], "spl": rec["spl"]}


def main() -> None:
    ap = argparse.ArgumentParser()
    ap.add_argument("--houses", type=int, default=60)
    ap.add_argument("--min-l", type=float, default=15.0)
    ap.add_argument("--most", type=int, default=16)
    ap.add_argument("--far-min-prob", type=float, default=None)
    ap.add_argument("--hold", type=int, default=0, help="NavigatorConfig.fallback_hold_steps")
    ap.add_argument("--export", default="data/exports/mp3d")
    ap.add_argument("--workers", type=int, default=2)
    ap.add_argument("--strategies", nargs="+", default=["cf", "random"])
    a = ap.parse_args()
    from navigator.eval.episodes import SuiteConfig, make_episodes

    eps = [e for e in make_episodes(SuiteConfig(world="mp3d", split="val", num_houses=a.houses, episodes_per_house=3))
           if e.geodesic_m >= a.min_l][: a.most]
    jobs = [(e.to_json(), s, a.far_min_prob, a.hold, a.export) for e in eps for s in a.strategies]
    with ProcessPoolExecutor(a.workers) as ex:
        out = list(ex.map(run, *zip(*jobs)))
    for r in out:
        print(json.dumps(r))
    for s in a.strategies:
        rs = [r for r in out if r["strategy"] == s]
        tot = Counter()
        for r in rs:
            tot.update(r["modes"])
        n = sum(tot.values())
        print(f"{s}: {len(rs)} episodes, success {np.mean([r['success'] for r in rs]):.2f}, SPL {np.mean([r['spl'] for r in rs]):.3f}, "
              f"modes {', '.join(f'{k} {v / n:.2f}' for k, v in tot.most_common())}, "
              f"goal switches per episode {np.mean([r['goal_switches'] for r in rs]):.1f}")


if __name__ == "__main__":
    main()

"""Navigator latency benchmark (`distnav bench nav`): per-module milliseconds per step in the
form of the paper's table IV, for Ours-CF with the simulated detector, in one process.

    distnav bench nav [--export data/exports/mp3d] [--world mp3d] [--houses 2] [--threads 2 1] [--predict-every 4]    # = python -m navigator.eval.bench_nav

One process, `--threads` torch threads (the evaluator's workers use 1 each); the simulator's
rendering is timed apart, since the paper's total leaves the sensor out. The network predicts
every `--predict-every` steps, 4 by default as in the mp3d suites (navigator/configs/mp3d.yaml;
the small world's suites predict every step: 1).
"""

from __future__ import annotations

import json
from dataclasses import replace

import torch

from datagen.stage_cli import save_results, stage_parser
from datagen.world.worlds import DEFAULT_WORLD, WORLDS
from navigator.agent.config import NavigatorConfig
from navigator.eval.episodes import SuiteConfig, make_episodes
from navigator.eval.evaluate import timing_ms
from navigator.eval.report import timing_markdown
from navigator.eval.runner import EvalConfig, run_house

PREDICT_EVERY_STEPS = 8  # the mp3d suites' prediction interval (navigator/configs/mp3d.yaml)


def bench(export: str, houses: int, threads: int, max_steps: int, world: str = DEFAULT_WORLD, predict_every: int = PREDICT_EVERY_STEPS) -> dict:
    torch.set_num_threads(threads)
    suite = SuiteConfig(world=world, num_houses=houses, episodes_per_house=1, max_steps=max_steps)
    nav = replace(NavigatorConfig(), predict_every_steps=predict_every)
    cfg = EvalConfig(export=export, out="/tmp/distnav-bench-nav", suite=suite, methods=("Ours-CF",), semantics=("detector",), figures=0,
                     navigator=nav)
    timing: dict[str, float] = {}
    for e in make_episodes(suite):
        runs = run_house(cfg, e.house_seed, [e])
        for k, v in runs.timing_ms.items():
            timing[k] = timing.get(k, 0.0) + v
    return timing_ms(timing, "Ours-CF")


def main(argv: list[str] | None = None, prog: str | None = None) -> None:
    ap = stage_parser(__doc__, prog)
    ap.add_argument("--export", default=EvalConfig.export, help="the export folder Ours-CF runs with")
    ap.add_argument("--world", type=str, default=DEFAULT_WORLD, choices=list(WORLDS), help="the named world of the test houses")
    ap.add_argument("--houses", type=int, default=2, help="test houses, one episode each")
    ap.add_argument("--max-steps", type=int, default=200, help="the step budget of an episode (actions)")
    ap.add_argument("--threads", type=int, nargs="+", default=[2, 1], help="torch thread counts, one measurement each")
    ap.add_argument("--predict-every", type=int, default=PREDICT_EVERY_STEPS,
                    help=f"steps between two predictions of the network (the mp3d suites': {PREDICT_EVERY_STEPS})")
    ap.add_argument("--out", type=str, default="data/bench/nav", help="folder of results.json and config.yaml")
    a = ap.parse_args(argv)
    out = {}
    for t in a.threads:
        ms = bench(a.export, a.houses, t, a.max_steps, a.world, a.predict_every)
        out[f"{t}_threads"] = {k: round(v, 1) for k, v in ms.items()}
        print(f"## {t} torch thread(s)\n")
        print(timing_markdown({k: v for k, v in ms.items() if not k.startswith("simulator")}))
        print(f"simulator + evaluator: {ms['simulator + evaluator']:.1f} ms per step\n", flush=True)
    print(json.dumps(out, indent=2))
    save_results(ap, a, a.out, out)


if __name__ == "__main__":
    main()

"""`distnav`: one command, one subcommand per user job (the Makefile's targets call these).

    distnav --help                     # the jobs, one line each
    distnav <job> --help               # every setting of a job, its type, default and unit
    distnav data --config datagen/configs/default.yaml --workers 2
    distnav train --config model/configs/default.yaml      # the rest goes to LightningCLI fit
    distnav eval --config navigator/configs/val.yaml --export data/exports/default
    distnav merge data/eval/h0_19 data/eval/h20_79 --out data/eval/h0_79   # disjoint eval runs
    distnav compare data/eval/mp3d data/eval/gen_small --out data/eval/generalisation   # runs side by side
    distnav table data/eval/mp3d_detector data/eval/mp3d_pp --out data/eval/mp3d_table_ii   # rows of one suite
    distnav bench all                  # or: bench world | data | train | nav | semexp

Every job but train reads its settings from flags and from YAML (`--config`, later files
and flags override earlier ones), prints them with `--print_config`, and writes the
resolved settings beside its outputs (datagen/stage_cli.py); train is LightningCLI's
`fit` (the same jsonargparse, its own config.yaml per run). A job's module is imported
only when it runs, so `distnav --help` is quick and `distnav eval` never loads Lightning.
"""

from __future__ import annotations

import importlib
import sys

# job -> (module whose main(argv, prog) runs it, one line for `distnav --help`)
JOBS: dict[str, tuple[str, str]] = {
    "data": ("datagen.dataset.generate", "generate a training store: random exploration of procedural houses -> Zarr"),
    "door-data": ("datagen.dataset.door_data", "RGB frames labelled 'a door in view' for DEF's door classifier -> Zarr"),
    "inspect": ("datagen.dataset.inspect_store", "a store's metadata, bin histograms over B_exp and a PNG of samples"),
    "draw": ("datagen.world.draw", "draw procedural houses: semantic top-down, distance to a target, its bins (PNG)"),
    "scan-report": ("datagen.world.scan_report", "whether scans were read right: floors, areas, objects, unmapped labels, findable targets, PNGs"),
    "stats": ("navigator.eval.episode_stats", "a world's houses: rooms, areas, outlines, objects, adjacency lifts; --episodes: a suite's l"),
    "train": ("model.train.cli", "train the distance UNet (LightningCLI fit: --config YAML ...) and export it"),
    "train-doors": ("model.train.doors", "train DEF's door classifier on door-data stores (LightningCLI fit) and export it"),
    "train-ssc": ("model.train.completion", "train SSCExp's scene completion on the distance stores (LightningCLI fit) and export it"),
    "train-semexp": ("navigator.rl.train", "train SemExp's global policy with stable-baselines3 PPO on the simulator and export it"),
    "door-metrics": ("model.door_net", "a door classifier's accuracy, precision and recall on door-data stores of held-out houses"),
    "export": ("model.train.export_ckpt", "export a training checkpoint as a navigator export, validated afresh"),
    "ablate": ("model.train.ablate", "the partition / regression ablation (table III): one run per variant, one table"),
    "eval": ("navigator.eval.evaluate", "score methods on ObjectNav episodes in held-out houses: SR, SPL, report"),
    "merge": ("navigator.eval.merge", "join the records of eval runs over disjoint houses (same settings) into one report"),
    "table": ("navigator.eval.table", "table II of one suite from eval runs that scored different rows (same episodes and settings)"),
    "compare": ("navigator.eval.compare", "finished eval runs side by side (worlds, exports): one table of success, SPL, paired differences"),
    "bench": ("", "benchmarks: bench world | data | train | nav | semexp | all"),
}
BENCHES: dict[str, tuple[str, str]] = {
    "world": ("datagen.world.bench_world", "houses per second, top-down rasterisation, ground truth"),
    "data": ("datagen.dataset.bench_data", "data generation: per frame, samples/s, bytes per sample, worker scaling"),
    "train": ("model.train.bench_train", "training samples/s per precision and layout, inference latency"),
    "nav": ("navigator.eval.bench_nav", "navigator milliseconds per step per module (table IV)"),
    "semexp": ("navigator.rl.bench_semexp", "SemExp training: environment and PPO frames per second"),
}
LIGHTNING_SUBCOMMANDS = ("fit", "validate", "test", "predict")


def _listing(title: str, jobs: dict[str, tuple[str, str]], usage: str) -> str:
    width = max(map(len, jobs)) + 2
    lines = [f"usage: {usage}", "", title, ""] + [f"  {name:<{width}}{line}" for name, (_, line) in jobs.items()]
    return "\n".join(lines) + "\n"


def usage() -> str:
    return _listing(
        "ObjectNav by distance prediction, every job of the pipeline:", JOBS, "distnav <job> [--help] [--config YAML] [options]",
    ) + "\n`distnav <job> --help` shows every setting of a job with its default; the Makefile's targets call these.\n"


def _run(module: str, argv: list[str], prog: str) -> None:
    importlib.import_module(module).main(argv, prog=prog)


def bench(argv: list[str]) -> None:
    """`distnav bench <which> [options]`, or `distnav bench all` (each with its defaults)."""
    names = " | ".join([*BENCHES, "all"])
    if not argv or argv[0] in ("-h", "--help"):
        sys.stdout.write(_listing("Benchmarks (each writes data/bench/<name>/results.json and config.yaml):",
                                  {**BENCHES, "all": ("", "all of them in turn, with their defaults")},
                                  f"distnav bench {{{names}}} [--help] [options]"))
        return
    which, rest = argv[0], argv[1:]
    if which == "all":
        if rest:
            sys.exit(f"distnav bench all takes no options (got {' '.join(rest)}); give them to one benchmark")
        for name, (module, _) in BENCHES.items():
            print(f"[bench] {name}", flush=True)
            _run(module, [], f"distnav bench {name}")
    elif which in BENCHES:
        _run(BENCHES[which][0], rest, f"distnav bench {which}")
    else:
        sys.exit(f"distnav bench: unknown benchmark {which!r}; expected one of {names}")


def main(argv: list[str] | None = None) -> None:
    argv = sys.argv[1:] if argv is None else list(argv)
    if not argv or argv[0] in ("-h", "--help", "help"):
        sys.stdout.write(usage())
        return
    job, rest = argv[0], argv[1:]
    if job not in JOBS:
        sys.exit(f"distnav: unknown job {job!r}; expected one of {', '.join(JOBS)} (distnav --help)")
    if job == "bench":
        bench(rest)
    elif job in ("train", "train-doors", "train-ssc"):
        # LightningCLI: `distnav train ...` is `fit ...`; a Lightning subcommand may be named.
        # (sys.argv stays as it is: a DDP launcher starts the other ranks with it.)
        import warnings

        module = importlib.import_module({"train": "model.train.cli", "train-doors": "model.train.doors",
                                          "train-ssc": "model.train.completion"}[job])
        warnings.filterwarnings("ignore", message="LightningCLI's args parameter is intended")
        module.main(args=rest if rest and rest[0] in LIGHTNING_SUBCOMMANDS else ["fit", *rest])
    else:
        _run(JOBS[job][0], rest, f"distnav {job}")


if __name__ == "__main__":
    main()

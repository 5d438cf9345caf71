"""`make ablate`: the paper's table III on our data: five distance partitions and the
continuous regression, trained on the same data with the same budget, one table.

    python -m model.train.ablate --config model/configs/default.yaml --out data/ablate [--max-epochs 1]
        [--variants bins_1_2_inf regression]
        [-- extra LightningCLI overrides, e.g. --trainer.limit_train_batches=50]

Each variant is a `python -m model.train.cli fit` run with its own export
(data/ablate/<name>/export) and log folder; the table (Markdown and JSON) lists their
validation metrics. The navigation columns of table III come from the evaluator.
"""

from __future__ import annotations

import argparse
import json
import math
import subprocess
import sys
from pathlib import Path

from datagen.world.bins import PAPER_PARTITIONS_M


def variants() -> list[tuple[str, list[str]]]:
    out = []
    for p in PAPER_PARTITIONS_M:
        name = "bins_" + "_".join("inf" if math.isinf(e) else f"{e:g}" for e in p)
        edges = "[" + ", ".join(".inf" if math.isinf(e) else f"{e}" for e in p) + "]"
        out.append((name, [f"--model.partition_m={edges}", "--model.regression=false"]))
    out.append(("regression", ["--model.regression=true"]))
    return out


def main(argv: list[str] | None = None) -> None:
    ap = argparse.ArgumentParser(description=__doc__, formatter_class=argparse.RawDescriptionHelpFormatter)
    ap.add_argument("--config", default="model/configs/default.yaml")
    ap.add_argument("--out", type=Path, default=Path("data/ablate"))
    ap.add_argument("--max-epochs", type=int, default=None)
    ap.add_argument("--variants", nargs="+", default=None, help="a subset of the variant names (default: all six)")
    ap.add_argument("extra", nargs=argparse.REMAINDER, help="overrides passed to every run (after --)")
    args = ap.parse_args(argv)
    extra = [a for a in args.extra if a != "--"]
    known = dict(variants())
    chosen = args.variants or list(known)
    unknown = [v for v in chosen if v not in known]
    if unknown:
        ap.error(f"unknown variant(s) {unknown}; known: {list(known)}")
    rows = []
    for name in chosen:
        overrides = known[name]
        run_dir = args.out / name
        export = run_dir / "export"
        cmd = [
            sys.executable, "-m", "model.train.cli", "fit", "--config", args.config, *overrides,
            f"--trainer.default_root_dir={run_dir}", f"--export_dir={export}",
            "--trainer.logger=lightning.pytorch.loggers.CSVLogger", f"--trainer.logger.save_dir={run_dir}",
            *([f"--trainer.max_epochs={args.max_epochs}"] if args.max_epochs else []), *extra,
        ]
        print(f"[ablate] {name}: {' '.join(cmd[1:])}", flush=True)
        subprocess.run(cmd, check=True)
        cfg = json.loads((export / "config.json").read_text())
        m = cfg["provenance"]["metrics"]
        rows.append({
            "variant": name, "partition_m": cfg["partition_m"], "val_loss": m.get("val_loss"),
            "mean_precision": m.get("val_mean_precision"), "mean_recall": m.get("val_mean_recall"),
            "mae_m": m.get("val_mae_m"), "export": str(export),
        })
    args.out.mkdir(parents=True, exist_ok=True)
    (args.out / "table.json").write_text(json.dumps(rows, indent=2))
    fmt = lambda v: "—" if v is None else f"{v:.3f}"  # noqa: E731
    lines = ["| variant | partition (m) | val loss | mean precision | mean recall | MAE (m) |", "|---|---|---|---|---|---|"]
    for r in rows:
        part = "regression" if r["partition_m"] is None else str(r["partition_m"]).replace("'", "")
        lines.append(f"| {r['variant']} | {part} | {fmt(r['val_loss'])} | {fmt(r['mean_precision'])} | {fmt(r['mean_recall'])} | {fmt(r['mae_m'])} |")
    (args.out / "table.md").write_text("\n".join(lines) + "\n")
    print("\n".join(lines))


if __name__ == "__main__":
    main()

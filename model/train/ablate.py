"""`distnav ablate`: the paper's table III on our data: five distance partitions and the
continuous regression, trained on the same data with the same budget, one table.

    distnav ablate --out data/ablate [--train-config model/configs/mp3d.yaml] [--max-epochs 1]
        [--variants bins_1_2_inf regression]
        [-- extra LightningCLI overrides, e.g. --trainer.limit_train_batches=50]
    (= python -m model.train.ablate ...; --config is a YAML of these settings)

Each variant is a `python -m model.train.cli fit` run with its own export
(data/ablate/<name>/export) and log folder; the table (Markdown and JSON) lists their
validation metrics. The navigation columns of table III come from the evaluator.
"""

from __future__ import annotations

import json
import math
import subprocess
import sys
from pathlib import Path

from datagen.stage_cli import save_config, stage_parser
from datagen.world.bins import PAPER_PARTITIONS_M


def variants() -> list[tuple[str, list[str]]]:
    out = []
    for p in PAPER_PARTITIONS_M:
        name = "bins_" + "_".join("inf" if math.isinf(e) else f"{e:g}" for e in p)
        edges = "[" + ", ".join(".inf" if math.isinf(e) else f"{e}" for e in p) + "]"
        out.append((name, [f"--model.partition_m={edges}", "--model.regression=false"]))
    out.append(("regression", ["--model.regression=true"]))
    return out


def main(argv: list[str] | None = None, prog: str | None = None) -> None:
    argv = sys.argv[1:] if argv is None else list(argv)
    cut = argv.index("--") if "--" in argv else len(argv)
    argv, extra = argv[:cut], argv[cut + 1:]  # after --: LightningCLI overrides for every run
    ap = stage_parser(__doc__, prog)
    ap.add_argument("--train-config", nargs="+", default=["model/configs/mp3d.yaml"],
                    help="the training YAML(s) every variant starts from, in order (a LightningCLI config chain)")
    ap.add_argument("--out", type=str, default="data/ablate", help="folder of the runs (<out>/<variant>/), table.md, table.json, config.yaml")
    ap.add_argument("--max-epochs", type=int | None, default=None, help="override the YAML's trainer.max_epochs")
    names = [n for n, _ in variants()]
    ap.add_argument("--variants", nargs="+", default=None, choices=names, metavar="NAME",
                    help=f"a subset of the variants {names}; null: all six")
    ap.add_argument("--overrides", nargs="*", default=[], help="LightningCLI overrides for every run (in a YAML; on the command line: after --)")
    args = ap.parse_args(argv)
    extra = [*args.overrides, *extra]
    out = Path(args.out)
    known = dict(variants())
    chosen = args.variants or list(known)
    save_config(ap, args, out / "config.yaml")
    rows = []
    for name in chosen:
        overrides = known[name]
        run_dir = out / name
        export = run_dir / "export"
        cmd = [
            sys.executable, "-m", "model.train.cli", "fit", *(a for c in args.train_config for a in ("--config", c)), *overrides,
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
    (out / "table.json").write_text(json.dumps(rows, indent=2))
    fmt = lambda v: "—" if v is None else f"{v:.3f}"  # noqa: E731
    lines = ["| variant | partition (m) | val loss | mean precision | mean recall | MAE (m) |", "|---|---|---|---|---|---|"]
    for r in rows:
        part = "regression" if r["partition_m"] is None else str(r["partition_m"]).replace("'", "")
        lines.append(f"| {r['variant']} | {part} | {fmt(r['val_loss'])} | {fmt(r['mean_precision'])} | {fmt(r['mean_recall'])} | {fmt(r['mae_m'])} |")
    (out / "table.md").write_text("\n".join(lines) + "\n")
    print("\n".join(lines))


if __name__ == "__main__":
    main()

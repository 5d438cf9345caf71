"""Export a training checkpoint (e.g. the best one of a run that was stopped) as a navigator
export, with its validation metrics measured afresh on the run's own validation houses.

    distnav export data/runs/default/tb/version_2/checkpoints/best-*.ckpt data/exports/default_best
        [--limit-val-batches 60] [--precision bf16-mixed]        # = python -m model.train.export_ckpt

`distnav train` exports at the end of fit by itself; this is for any other checkpoint. The
data settings (stores, split seed, validation fraction) come from the checkpoint's saved
data-module hyperparameters, so the validation houses are the run's. The checkpoint is read
weights-only (model.train.module.load_checkpoint): one that pickles code is refused.
"""

from __future__ import annotations

import inspect
import json
import pickle
import platform
from pathlib import Path

import lightning as L
import torch

from datagen.stage_cli import invocation, stage_parser
from model.precision import CPU_BF16_SETTINGS
from model.train.cpu_precision import cpu_precision
from model.train.datamodule import DistanceDataModule
from model.train.module import CHECKPOINT_SAFE_GLOBALS, DistanceModel, UnsafeCheckpointError, load_checkpoint


def export_checkpoint(ckpt: Path, out: Path, limit_val_batches: int = 60, precision: str = "bf16-mixed", cpu_bf16: str = "auto") -> Path:
    if not ckpt.is_file():
        raise FileNotFoundError(f"checkpoint {ckpt} does not exist")
    raw = load_checkpoint(ckpt)  # weights-only: a checkpoint that pickles code is refused, not run
    if not isinstance(raw.get("datamodule_hyper_parameters"), dict):
        raise ValueError(f"checkpoint {ckpt} has no saved data-module hyperparameters: not a distnav training checkpoint")
    try:  # weights-only again (init_from is not read again)
        with torch.serialization.safe_globals(CHECKPOINT_SAFE_GLOBALS):
            model = DistanceModel.load_from_checkpoint(ckpt, map_location="cpu", weights_only=True)
    except pickle.UnpicklingError as e:  # the file changed since load_checkpoint read it
        raise UnsafeCheckpointError(f"checkpoint {ckpt}: refused by the weights-only load ({str(e)[:300]})") from e
    except (KeyError, TypeError, ValueError, RuntimeError) as e:  # hyperparameters or weights of another DistanceModel
        raise ValueError(f"checkpoint {ckpt}: not a checkpoint of this distnav's DistanceModel ({type(e).__name__}: {e})") from e
    known = set(inspect.signature(DistanceDataModule.__init__).parameters) - {"self"}
    dm_hp = {k: v for k, v in raw["datamodule_hyper_parameters"].items() if k in known}
    dm = DistanceDataModule(**{**dm_hp, "num_workers": min(int(dm_hp.get("num_workers", 0)), 2)})
    precision = cpu_precision(precision, cpu_bf16)  # bf16 only where this CPU has bf16 kernels
    trainer = L.Trainer(accelerator="cpu", devices=1, precision=precision, limit_val_batches=limit_val_batches,
                        logger=False, enable_checkpointing=False, enable_progress_bar=False, enable_model_summary=False)
    trainer.validate(model, datamodule=dm, verbose=False)
    metrics = {k: float(v) for k, v in trainer.callback_metrics.items() if torch.is_tensor(v) and v.numel() == 1}
    provenance = {
        "command": invocation("model.train.export_ckpt"),
        "checkpoint": str(ckpt),
        "global_step": int(raw.get("global_step", -1)),
        "epochs": int(raw.get("epoch", -1)),
        "hardware": f"{platform.processor() or platform.machine()}, {torch.get_num_threads()} threads",
        "precision": precision,
        "stores": list(dm_hp.get("stores", [])),
        "metrics": metrics,
        "metrics_from": f"validation of the checkpoint on {limit_val_batches} batches of the run's validation houses",
    }
    path = model.export(out, provenance)
    print(f"exported {ckpt} to {path}: {json.dumps(metrics)}")
    return path


def main(argv: list[str] | None = None, prog: str | None = None) -> None:
    ap = stage_parser(__doc__, prog)
    ap.add_argument("checkpoint", type=str, help="a Lightning checkpoint of distnav training (.ckpt)")
    ap.add_argument("out", type=str, help="the export folder to write (config.json + model.safetensors)")
    ap.add_argument("--limit-val-batches", type=int, default=60, help="validation batches of the run's held-out houses")
    ap.add_argument("--precision", default="bf16-mixed", help="Lightning precision of the validation")
    ap.add_argument("--cpu-bf16", default="auto", choices=CPU_BF16_SETTINGS,
                    help="a bf16 --precision: auto (kept where the CPU has bf16 kernels, else 32-true), on, off")
    a = ap.parse_args(argv)
    export_checkpoint(Path(a.checkpoint), Path(a.out), a.limit_val_batches, a.precision, a.cpu_bf16)


if __name__ == "__main__":
    main()

"""`distnav train`: LightningCLI over DistanceModel and DistanceDataModule, then an export.

    distnav train --config model/configs/default.yaml          # = python -m model.train.cli fit --config ...
    distnav train --config model/configs/default.yaml --trainer.limit_train_batches=2
    distnav train --config model/configs/default.yaml --ckpt_path data/runs/default/.../last.ckpt
    distnav train --config model/configs/paper.yaml --trainer.devices=8 --trainer.strategy=ddp
    distnav train --help                                       # every setting with its default

Several --config files compose in order (model/configs/continue.yaml after default.yaml,
...; `make reproduce` runs the shipped export's chain). The resolved config is saved into
each run's log folder; `--export_dir` (set in each YAML: data/exports/<config name>)
receives config.json + model.safetensors after fitting.
"""

from __future__ import annotations

import json
import os
import platform
import time

import torch
from lightning.pytorch.cli import LightningCLI

from datagen.stage_cli import invocation
from model.train.cpu_precision import add_cpu_bf16_argument, apply_cpu_bf16
from model.train.datamodule import DistanceDataModule
from model.train.module import DistanceModel


class DistanceCLI(LightningCLI):
    def add_arguments_to_parser(self, parser) -> None:
        parser.link_arguments("data.frontier_radius_m", "model.frontier_radius_m")
        parser.add_argument("--export_dir", type=str | None, default=None, help="export the fitted model here")
        add_cpu_bf16_argument(parser)

    def before_instantiate_classes(self) -> None:
        apply_cpu_bf16(self.config[self.subcommand] if self.subcommand else self.config)

    def before_fit(self) -> None:
        self._t0 = time.time()

    def after_fit(self) -> None:
        folder = self.config[self.subcommand].get("export_dir")
        self._save_last()
        if not folder:
            return
        has_val = self.trainer.limit_val_batches != 0 and len(getattr(self.datamodule, "val_set", ())) > 0
        if has_val and self.model.validated_at_step != self.trainer.global_step:
            # the run stopped between two validations (max_steps or max_time inside an
            # interval): validate the weights that are exported, so that their metrics are
            # theirs (on every rank, as validation is collective under DDP)
            self.trainer.validate(self.model, datamodule=self.datamodule, verbose=False)
        if not self.trainer.is_global_zero:
            return
        metrics = {k: float(v) for k, v in self.trainer.callback_metrics.items() if torch.is_tensor(v) and v.numel() == 1}
        provenance = {
            "command": invocation("model.train.cli"),
            "global_step": int(self.trainer.global_step),
            "metrics_at_step": self.model.validated_at_step,
            "epochs": int(self.trainer.current_epoch),
            "seconds": round(time.time() - self._t0, 1),
            "hardware": f"{platform.processor() or platform.machine()}, {torch.get_num_threads()} threads"
            + (f", {torch.cuda.get_device_name(0)}" if torch.cuda.is_available() else ""),
            "precision": str(self.trainer.precision),
            "stores": list(self.datamodule.hparams.stores),
            "metrics": metrics,
        }
        path = self.model.export(folder, provenance)
        print(f"exported to {path}: {json.dumps(metrics)}")

    def _save_last(self) -> None:
        """Make last.ckpt the final step's. ModelCheckpoint writes it after each validation,
        so a run that max_steps or max_time stops inside an interval would otherwise leave
        the last validation's, and resuming it would redo the steps since (on every rank:
        saving is collective under DDP)."""
        cb = self.trainer.checkpoint_callback
        # (with save_last="link" the save replaces the link by a file; the checkpoint it
        # linked to stays as it was)
        if cb is None or not getattr(cb, "save_last", False) or not cb.dirpath:
            return
        path = cb.last_model_path or os.path.join(cb.dirpath, cb.CHECKPOINT_NAME_LAST + cb.FILE_EXTENSION)
        self.trainer.save_checkpoint(path)
        cb.last_model_path = path


def main(args: list[str] | None = None) -> DistanceCLI:
    return DistanceCLI(DistanceModel, DistanceDataModule, save_config_kwargs={"overwrite": True}, args=args)


if __name__ == "__main__":
    main()

"""A LightningCLI that exports the fitted network after `fit` (`--export_dir`): the small
models' CLIs (model/train/doors.py, model/train/completion.py). Each gives its module name
(`MODULE`), its save function (`SAVE(net, folder, provenance)`) and the provenance fields
of its data (`data_provenance`)."""

from __future__ import annotations

import time

import torch
from lightning.pytorch.cli import LightningCLI

from datagen.stage_cli import invocation
from model.train.cpu_precision import add_cpu_bf16_argument, apply_cpu_bf16


class ExportingCLI(LightningCLI):
    MODULE = ""  # the module whose main() this is: the provenance's command
    SAVE = staticmethod(lambda net, folder, provenance: None)  # replaced by each CLI: its export format

    def add_arguments_to_parser(self, parser) -> None:
        parser.add_argument("--export_dir", type=str | None, default=None, help="export the fitted network here")
        add_cpu_bf16_argument(parser)

    def before_instantiate_classes(self) -> None:
        apply_cpu_bf16(self.config[self.subcommand] if self.subcommand else self.config)

    def before_fit(self) -> None:
        self._t0 = time.time()

    def data_provenance(self) -> dict:
        return {}

    def after_fit(self) -> None:
        folder = self.config[self.subcommand].get("export_dir")
        if not folder or not self.trainer.is_global_zero:
            return
        if self.trainer.limit_val_batches != 0:  # the exported weights' own metrics
            self.trainer.validate(self.model, datamodule=self.datamodule, verbose=False)
        metrics = {k: float(v) for k, v in self.trainer.callback_metrics.items() if torch.is_tensor(v) and v.numel() == 1}
        provenance = {"command": invocation(self.MODULE), "global_step": int(self.trainer.global_step),
                      "seconds": round(time.time() - self._t0, 1), "precision": str(self.trainer.precision), "metrics": metrics, **self.data_provenance()}
        type(self).SAVE(self.model.net.to(memory_format=torch.contiguous_format), folder, provenance)
        print(f"exported to {folder}: {metrics}")

"""The LightningModule: the UNet, its loss on B_exp, validation metrics, image panels, export.

One `_common_step(batch, stage)` serves train / val / test and logs f"{stage}_loss".
Validation accumulates a bin confusion matrix over B_exp and logs the paper's table I
metrics: per-bin precision and recall and their means, plus per-target accuracy; the
regression variant also logs its MAE (metres, on the clipped distance) and the same bin
metrics after binning its prediction with the default partition.
"""

from __future__ import annotations

import math
import pathlib
from pathlib import Path

import lightning as L
import torch

from datagen.spec import SPEC
from datagen.world.bins import DEFAULT_PARTITION_M, validate_partition
from datagen.world.categories import TARGET_CATEGORIES
from model.export import ExportConfig, load_export, save_export
from model.losses import (
    MaskedCells,
    bin_weights,
    bins_from_distance,
    confusion,
    confusion_metrics,
    huber_error,
    near_cost,
    target_seen,
    weighted_ce,
)
from model.network import DistanceUNet, UNetConfig

LR_SCHEDULES = ("constant", "cosine")
# `compile`: torch.compile of the network's forward (and, through AOT autograd, its
# backward). On this 2-core CPU (torch 2.13, bf16 + channels_last, width 16, batch 8)
# inductor compiles for 45-70 s (a few seconds once its on-disk cache holds the graphs) and
# then trains slower, 9.0 against 11.7 samples/s (alternating steps in one process), so it
# is off by default: an option for a GPU. "aot_eager" / "eager" trace without generating code
# (a check of the capture, for tests).
COMPILE_BACKENDS = ("inductor", "aot_eager", "eager")


def lr_factor(step: int, schedule: str, warmup_steps: int, total_steps: int, min_fraction: float) -> float:
    """Multiplier of the peak learning rate at optimiser step `step`: a linear warm-up over
    `warmup_steps`, then constant, or a cosine from 1 down to `min_fraction` at
    `total_steps` (held there after)."""
    if step < warmup_steps:
        return (step + 1) / warmup_steps
    if schedule == "constant":
        return 1.0
    span = max(total_steps - warmup_steps, 1)
    t = min(max(step - warmup_steps, 0) / span, 1.0)
    return min_fraction + (1.0 - min_fraction) * 0.5 * (1.0 + math.cos(math.pi * t))


# What a distnav training checkpoint pickles beyond tensors and plain containers (dict,
# list, tuple, OrderedDict, str, numbers, None), which torch's weights-only load reads by
# itself: nothing, in the checkpoints of a LightningCLI run (default.yaml's callbacks,
# bf16-mixed and 32-true, checked with torch.serialization.get_unsafe_globals_in_checkpoint);
# a data module made in Python with pathlib stores pickles its paths.
CHECKPOINT_SAFE_GLOBALS = [pathlib.PosixPath, pathlib.PurePosixPath]


class UnsafeCheckpointError(ValueError):
    """A checkpoint that pickles other objects than tensors and plain values: code that a
    full unpickling would run. It is refused, never unpickled."""


def load_checkpoint(path: Path, what: str = "checkpoint", expected: str = "a readable checkpoint") -> dict:
    """A training checkpoint, read with torch.load(weights_only=True) (and the
    CHECKPOINT_SAFE_GLOBALS): one that pickles anything else is an UnsafeCheckpointError,
    an unreadable one a ValueError, each naming `what` and the path."""
    try:
        with torch.serialization.safe_globals(CHECKPOINT_SAFE_GLOBALS):
            ckpt = torch.load(path, map_location="cpu", weights_only=True)
    except Exception as e:
        try:
            with torch.serialization.safe_globals(CHECKPOINT_SAFE_GLOBALS):
                unsafe = torch.serialization.get_unsafe_globals_in_checkpoint(path)
        except Exception:  # not a zip checkpoint at all
            unsafe = []
        if unsafe:
            raise UnsafeCheckpointError(
                f"{what} {path}: refused, it pickles {unsafe}, which a weights-only load does not run "
                "(a distnav training checkpoint holds tensors and plain values only)"
            ) from e
        raise ValueError(f"{what} {path}: not {expected} ({type(e).__name__}: {str(e)[:300]})") from e
    if not isinstance(ckpt, dict):
        raise ValueError(f"{what} {path}: not {expected} (it holds a {type(ckpt).__name__}, not a dict)")
    return ckpt


def _read_source(path: Path) -> tuple[dict[str, torch.Tensor], tuple[float, ...] | None]:
    """The network weights of an export folder (read by model.export.load_export) or of a
    Lightning checkpoint of this module, and the distance partition they were trained for
    (None: regression)."""
    if path.is_dir():
        try:
            net, cfg = load_export(path)
        except (FileNotFoundError, ValueError) as e:
            raise type(e)(f"init_from {path}: {e}") from e
        # same shapes in another channel or target order: load_export refused it (datagen.spec)
        return net.state_dict(), cfg.partition_m
    if not path.is_file():
        raise FileNotFoundError(f"init_from {path}: no such export folder or checkpoint")
    # a checkpoint this module wrote: tensors and plain hyperparameters, no pickled code
    ckpt = load_checkpoint(path, "init_from", "an export folder or a readable checkpoint")
    state = ckpt.get("state_dict")
    if not isinstance(state, dict) or not any(k.startswith("net.") for k in state):
        raise ValueError(f"init_from {path}: not a checkpoint of model.train.module.DistanceModel (no net.* weights)")
    hp = ckpt.get("hyper_parameters") or {}
    if not isinstance(hp, dict):
        raise ValueError(f"init_from {path}: its hyper_parameters are a {type(hp).__name__}, not a dict")
    partition = None if hp.get("regression") else validate_partition(hp.get("partition_m", DEFAULT_PARTITION_M))
    return {k[4:]: v for k, v in state.items() if k.startswith("net.")}, partition


def init_weights(net: torch.nn.Module, source: str | Path) -> tuple[list[str], tuple[float, ...] | None]:
    """Fine-tuning: load every weight of `source` (an export folder or a checkpoint) into
    `net`; each must exist in `net` with the same shape (the same width and partition).
    The weights `net` has beyond them (context blocks added, see model/network.py) keep
    their initialisation. Returns their state-dict names (the module keeps them as
    `new_weights`) and the partition the source was trained for (None: regression)."""
    path = Path(source)
    state, partition = _read_source(path)
    own = net.state_dict()
    unknown = sorted(set(state) - set(own))
    wrong = sorted(k for k in set(state) & set(own) if state[k].shape != own[k].shape)
    if unknown or wrong:
        names = (unknown + wrong)[:4]
        raise ValueError(
            f"init_from {path}: weights that this network does not have or has in another shape "
            f"(another width, partition, head or context_dilations?): {names}{' ...' if len(unknown) + len(wrong) > 4 else ''}"
        )
    absent = sorted(k for k in own if k not in state and not k.startswith("context."))
    if absent:
        raise ValueError(f"init_from {path}: lacks weights of this network outside the context blocks: {absent[:4]}")
    net.load_state_dict(state, strict=False)
    return sorted(k for k in own if k not in state), partition


class DistanceModel(L.LightningModule):
    def __init__(
        self,
        width: int = 16,
        partition_m: list[float] = list(DEFAULT_PARTITION_M),  # noqa: B006 (a list, as the CLI reads it)
        regression: bool = False,
        max_distance_m: float = 12.0,
        lr: float = 1e-3,
        weight_decay: float = 0.0,
        lr_schedule: str = "constant",
        warmup_steps: int = 0,
        min_lr_fraction: float = 0.05,
        channels_last: bool = True,
        frontier_radius_m: float = SPEC.map.frontier_radius_m,
        log_images: bool = True,
        context_dilations: list[int] = [],  # noqa: B006 (CLI literal); see model/network.py
        upsample: str = "bilinear",  # "bilinear" or "nearest": see model/network.py UNetConfig
        init_from: str | None = None,
        seen_target_weight: float = 1.0,
        near_cost_weight: float = 0.0,  # see model/losses.py near_cost; 0: DESIGN.md's loss
        compile: bool = False,  # noqa: A002 (the CLI's name); see compile_backend
        compile_backend: str = "inductor",
    ):
        super().__init__()
        self.save_hyperparameters()
        self.partition = validate_partition(partition_m)
        # metrics of the regression variant bin its prediction with the default partition
        self.metric_partition = validate_partition(DEFAULT_PARTITION_M) if regression else self.partition
        if max_distance_m <= 0 or lr <= 0:
            raise ValueError(f"max_distance_m and lr must be > 0, got {max_distance_m}, {lr}")
        if not (isinstance(seen_target_weight, (int, float)) and 0 <= seen_target_weight < math.inf):
            raise ValueError(f"seen_target_weight must be a number >= 0, got {seen_target_weight!r}")
        if not (isinstance(near_cost_weight, (int, float)) and 0 <= near_cost_weight < math.inf):
            raise ValueError(f"near_cost_weight must be a number >= 0, got {near_cost_weight!r}")
        if near_cost_weight and regression:
            raise ValueError(f"near_cost_weight ({near_cost_weight}) is a cost on bins: it needs regression false")
        if lr_schedule not in LR_SCHEDULES:
            raise ValueError(f"lr_schedule must be one of {LR_SCHEDULES}, got {lr_schedule!r}")
        if warmup_steps < 0 or not 0 <= min_lr_fraction <= 1:
            raise ValueError(f"need warmup_steps >= 0 and 0 <= min_lr_fraction <= 1, got {warmup_steps}, {min_lr_fraction}")
        if not isinstance(compile, bool) or not isinstance(compile_backend, str) or compile_backend not in COMPILE_BACKENDS:
            raise ValueError(f"compile must be a bool and compile_backend one of {COMPILE_BACKENDS}, got {compile!r}, {compile_backend!r}")
        nb = 0 if regression else len(self.partition)
        self.net = DistanceUNet(UNetConfig(num_bins=nb, width=width, context_dilations=tuple(context_dilations), upsample=upsample))
        self.new_weights: list[str] = []
        if init_from:
            self.new_weights, theirs = init_weights(self.net, init_from)
            mine = None if regression else tuple(self.partition)
            if theirs != mine:
                raise ValueError(f"init_from {init_from}: trained for the partition {theirs} (None: regression), this model has {mine}")
        if channels_last:
            self.net = self.net.to(memory_format=torch.channels_last)
        if compile:
            # in place: the weights keep their names (checkpoints, init_from and export alike)
            self.net.compile(backend=compile_backend)
        self.register_buffer("weights", bin_weights(max(nb, 2)), persistent=False)
        self._conf: torch.Tensor | None = None
        self.validated_at_step: int | None = None
        self._abs_err = [0.0, 0.0]
        self._panel: dict | None = None

    @classmethod
    def load_from_checkpoint(cls, checkpoint_path, *args, **kwargs):
        """As Lightning's, except that a fine-tuned run's `init_from` is not read again:
        the checkpoint holds every weight (and the source may be gone)."""
        kwargs.setdefault("init_from", None)
        return super().load_from_checkpoint(checkpoint_path, *args, **kwargs)

    def _input(self, maps: torch.Tensor) -> torch.Tensor:
        x = maps.float()
        return x.contiguous(memory_format=torch.channels_last) if self.hparams.channels_last else x

    def forward(self, maps: torch.Tensor) -> torch.Tensor:
        return self.net.split_targets(self.net(self._input(maps)))

    def _common_step(self, batch: dict, stage: str, batch_idx: int) -> torch.Tensor:
        dist = batch["distance"].float()
        mask = batch["mask"].bool()
        # (sample, target) pairs whose target is on the input map weigh seen_target_weight
        seen = target_seen(batch["map"], self.net.config.num_targets)
        hp = self.hparams
        weight = None if hp.seen_target_weight == 1 else torch.where(seen, float(hp.seen_target_weight), 1.0)
        # the loss on B_exp's cells alone, gathered once (MaskedCells: the same value as the
        # whole-map error under masked_mean, for a fraction of the work)
        cells = MaskedCells(mask)
        if stage == "train" and not hp.compile:
            # training needs no whole-map output: the 1 x 1 head runs on B_exp's cells only
            # (DistanceUNet.head_at; a compiled network keeps its whole-map forward)
            out, picked = None, self.net.head_at(cells.take(self.net.features(self._input(batch["map"]))))
        else:
            out = self(batch["map"])
            picked = cells.take(out)
        if hp.regression:
            err = huber_error(picked, cells.take(dist), hp.max_distance_m)
            pred_bins = None if out is None else bins_from_distance(out.detach().float().clamp_min(0), self.metric_partition)
        else:
            true = bins_from_distance(cells.take(dist), self.partition)
            err = weighted_ce(picked, true, self.weights)
            if hp.near_cost_weight:
                err = err + hp.near_cost_weight * near_cost(picked, true)
            pred_bins = None if out is None else out.detach().argmax(2)
        loss = cells.mean(err, weight)  # the per-cell error once, for both losses
        if not torch.isfinite(loss):
            raise FloatingPointError(
                f"non-finite {stage} loss ({loss.item()}) at global step {self.global_step}, batch {batch_idx}: "
                "lower the learning rate, or check the data (python -m datagen.dataset.inspect_store)"
            )
        self.log(f"{stage}_loss", loss, prog_bar=True, on_step=stage == "train", on_epoch=True, batch_size=len(dist), sync_dist=stage != "train")
        if stage != "train":
            # the loss on what the navigator asks (targets not on the map), whatever the weight
            self.log(f"{stage}_loss_unseen", cells.mean(err.detach(), (~seen).float()), on_epoch=True, batch_size=len(dist), sync_dist=True)
            true_bins = bins_from_distance(dist, self.metric_partition)
            nbm = len(self.metric_partition)
            conf = torch.stack([confusion(pred_bins, true_bins, mask, nbm),
                                confusion(pred_bins, true_bins, mask.unsqueeze(1) & ~seen[:, :, None, None], nbm)])
            self._conf = conf if self._conf is None else self._conf + conf
            if self.hparams.regression:
                err = (out.detach().float() - dist.clamp(max=self.hparams.max_distance_m)).abs()
                m = mask.unsqueeze(1).expand_as(err)
                self._abs_err[0] += float(err[m].sum())
                self._abs_err[1] += float(m.sum())
            if self._panel is None and self.hparams.log_images:
                self._panel = {"map": batch["map"][0].cpu(), "pred": pred_bins[0].cpu(), "true": true_bins[0].cpu(), "mask": mask[0].cpu()}
        return loss

    def training_step(self, batch, batch_idx):
        return self._common_step(batch, "train", batch_idx)

    def validation_step(self, batch, batch_idx):
        return self._common_step(batch, "val", batch_idx)

    def test_step(self, batch, batch_idx):
        return self._common_step(batch, "test", batch_idx)

    def predict_step(self, batch, batch_idx):
        return self(batch["map"])

    def _epoch_metrics(self, stage: str) -> None:
        if self._conf is None:
            return
        conf = self._conf
        if self.trainer is not None and self.trainer.world_size > 1:
            conf = self.all_gather(conf).sum(0)
        m, unseen = confusion_metrics(conf[0]), confusion_metrics(conf[1])
        # all pairs, and the pairs whose target is not on the map (what the navigator asks)
        for prefix, mm in ((stage, m), (f"{stage}_unseen", unseen)):
            self.log(f"{prefix}_mean_precision", mm["mean_precision"].float(), sync_dist=False)
            self.log(f"{prefix}_mean_recall", mm["mean_recall"].float(), sync_dist=False)
            for i in range(len(mm["precision"])):
                self.log(f"{prefix}_precision_bin{i}", mm["precision"][i].float())
                self.log(f"{prefix}_recall_bin{i}", mm["recall"][i].float())
        for i, t in enumerate(TARGET_CATEGORIES):
            self.log(f"{stage}_accuracy_{t.replace(' ', '_')}", m["target_accuracy"][i].float())
        if self.hparams.regression and self._abs_err[1] > 0:
            self.log(f"{stage}_mae_m", self._abs_err[0] / self._abs_err[1])
        self.last_metrics = {k: v.tolist() for k, v in m.items()}
        self.last_metrics.update({f"unseen_{k}": v.tolist() for k, v in unseen.items()})
        self._log_panel(stage)
        self._conf, self._abs_err, self._panel = None, [0.0, 0.0], None

    def _log_panel(self, stage: str) -> None:
        """Map, prediction, GT bins and loss mask of one sample (first target) to TensorBoard."""
        p = self._panel
        logger = getattr(self, "logger", None)
        if p is None or logger is None or not hasattr(getattr(logger, "experiment", None), "add_image"):
            return
        nb = len(self.metric_partition)
        occupancy = (p["map"][0].float() * 0.6 + p["map"][1].float() * 0.4)
        tiles = [occupancy, p["pred"][0].float() / (nb - 1), p["true"][0].float() / (nb - 1), p["mask"].float()]
        img = torch.cat([t.flip(0) for t in tiles], dim=1).clamp(0, 1).unsqueeze(0)
        logger.experiment.add_image(f"{stage}/map_pred_gt_mask", img, self.current_epoch)

    def on_validation_epoch_end(self) -> None:
        self._epoch_metrics("val")
        if self.trainer is not None and not self.trainer.sanity_checking:
            self.validated_at_step = int(self.global_step)  # the step whose weights the val metrics describe

    def on_test_epoch_end(self) -> None:
        self._epoch_metrics("test")

    def configure_optimizers(self):
        opt = torch.optim.Adam(self.parameters(), lr=self.hparams.lr, weight_decay=self.hparams.weight_decay)
        h = self.hparams
        if h.lr_schedule == "constant" and h.warmup_steps == 0:
            return opt
        total = float(self.trainer.estimated_stepping_batches) if self.trainer is not None else 0.0
        if h.lr_schedule == "cosine" and not 0 < total < math.inf:
            raise ValueError(
                "lr_schedule 'cosine' needs a finite number of steps: set trainer.max_steps "
                f"(or max_epochs), got an estimate of {total}"
            )
        total = int(total) if math.isfinite(total) else 0  # a constant schedule with warm-up needs no end
        factor = lambda step: lr_factor(step, h.lr_schedule, h.warmup_steps, total, h.min_lr_fraction)  # noqa: E731
        sched = torch.optim.lr_scheduler.LambdaLR(opt, factor)
        return {"optimizer": opt, "lr_scheduler": {"scheduler": sched, "interval": "step", "name": "lr"}}

    def export(self, folder: str | Path, provenance: dict | None = None) -> Path:
        net = DistanceUNet(self.net.config)
        net.load_state_dict({k: v.contiguous() for k, v in self.net.state_dict().items()})
        cfg = ExportConfig(
            network=net.config, partition_m=None if self.hparams.regression else tuple(self.partition),
            max_distance_m=self.hparams.max_distance_m, frontier_radius_m=self.hparams.frontier_radius_m,
            provenance=provenance or {},
        )
        return save_export(net, folder, cfg)


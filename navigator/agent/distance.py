"""Where the navigator's distance map comes from: the trained model (an export) or, for the
Oracle, the ground truth.

    source = ModelDistance.from_export("data/exports/mp3d")
    pred = source.predict(local_map, local_grid)      # Prediction: metres, bins, "far"

A bin prediction becomes metres for the strategies' argmin in one of two ways (DESIGN.md
section 3), `bin_value`:
- "expected" (default): the expected value of the bin representatives under the predicted
  bin probabilities; it ranks cells inside one bin by the model's confidence, so ties are
  rare and the argmin is stable from step to step.
- "midpoint": the representative of the most likely bin (its midpoint, twice the lower edge
  for the open last bin); whole regions tie and the planner distance breaks the ties.
The regression variant predicts metres directly. "far" marks cells whose most likely bin is
the last (open) one; for the regression model and the oracle, cells at or beyond the last
finite edge of the default partition (8 m). When every candidate is far, the strategies
fall back to random exploration.
"""

from __future__ import annotations

from pathlib import Path
from typing import Protocol

import cv2
import numpy as np
import torch

from datagen.world.bins import DEFAULT_PARTITION_M, bin_midpoints_m, distance_to_bins, validate_partition
from datagen.world.categories import MAP_CHANNELS
from datagen.world.topdown import GridSpec
from model.precision import cpu_bf16_is_native

BIN_VALUES = ("expected", "midpoint")


def check_far_min_prob(far_min_prob: float | None) -> None:
    """NavigatorConfig.far_min_prob and ModelDistance's: None or in (0, 1]."""
    if far_min_prob is not None and not 0 < far_min_prob <= 1:
        raise ValueError(f"far_min_prob must be in (0, 1] or None, got {far_min_prob}")


class Prediction:
    """One distance prediction of the local map, for `partition_m`: `value_m` (n_T, S, S)
    float32 metres (inf allowed), `bins` (n_T, S, S) int8 the most likely bin, `far`
    (n_T, S, S) bool in the last (open) bin. It is made from a bin model's logits or from
    metres (the regression model, the ground truth: the bins of the metres), and each field
    is computed on first use, so a caller that needs one target (`target_value_m`,
    `target_far`) does not pay for all six."""

    def __init__(self, partition_m: tuple[float, ...], value_m: np.ndarray | None = None,
                 logits: torch.Tensor | None = None, mids: torch.Tensor | None = None, bin_value: str = "expected",
                 far_min_prob: float | None = None):
        if (value_m is None) == (logits is None):
            raise ValueError("a Prediction is made from either metres (value_m) or logits")
        # far_min_prob: from logits, "far" is P(last bin) >= far_min_prob instead of the
        # last bin being the most likely one (NavigatorConfig.far_min_prob)
        self.far_min_prob = far_min_prob if logits is not None else None
        self.partition_m = partition_m
        self._value, self._bins, self._far = value_m, None, None
        self._logits, self._mids, self._bin_value = logits, mids, bin_value
        self._last = len(partition_m) - 1

    def _value_of(self, logits: torch.Tensor) -> np.ndarray:
        """Metres from (..., n_b, S, S) logits."""
        mids = self._mids.view(-1, 1, 1)
        if self._bin_value == "expected":
            v = (torch.softmax(logits, dim=-3) * mids).sum(dim=-3)
        else:
            v = mids[:, 0, 0][logits.argmax(dim=-3)]
        return v.numpy().astype(np.float32, copy=False)

    def _bins_of(self, t: int | slice) -> np.ndarray:
        if self._logits is None:
            return distance_to_bins(self._value[t], self.partition_m).astype(np.int8)
        return self._logits[t].argmax(dim=-3).numpy().astype(np.int8)

    @property
    def value_m(self) -> np.ndarray:
        if self._value is None:
            self._value = self._value_of(self._logits)
        return self._value

    @property
    def bins(self) -> np.ndarray:
        if self._bins is None:
            self._bins = self._bins_of(slice(None))
        return self._bins

    def _far_of(self, t: int | slice) -> np.ndarray:
        if self.far_min_prob is None:
            return (self.bins[t] if self._bins is not None else self._bins_of(t)) == self._last
        p_last = torch.softmax(self._logits[t].float(), dim=-3).select(-3, self._last)
        return p_last.numpy() >= self.far_min_prob

    @property
    def far(self) -> np.ndarray:
        if self._far is None:
            self._far = self._far_of(slice(None))
        return self._far

    def target_value_m(self, t: int) -> np.ndarray:
        return self._value[t] if self._value is not None else self._value_of(self._logits[t])

    def target_far(self, t: int) -> np.ndarray:
        return self.far[t] if self._far is not None else self._far_of(t)


def smooth_value(value_m: np.ndarray, sigma_cells: float) -> np.ndarray:
    """A Gaussian-weighted mean of the finite values around each cell (float32): inf cells
    (the oracle's unreachable ones) neither spread nor count, and stay inf where no finite
    value is within reach of the kernel."""
    finite = np.isfinite(value_m)
    w = finite.astype(np.float32)
    v = np.where(finite, value_m, 0.0).astype(np.float32)
    num = cv2.GaussianBlur(v, (0, 0), sigma_cells, borderType=cv2.BORDER_CONSTANT)
    den = cv2.GaussianBlur(w, (0, 0), sigma_cells, borderType=cv2.BORDER_CONSTANT)
    with np.errstate(divide="ignore", invalid="ignore"):
        out = num / den
    return np.where(den > 1e-6, out, np.inf).astype(np.float32)


class DistanceSource(Protocol):
    partition_m: tuple[float, ...]

    def predict(self, local_map: np.ndarray, local_grid: GridSpec) -> Prediction: ...


@torch.inference_mode()
def forward_one(net: torch.nn.Module, local_map: np.ndarray, device: torch.device, bf16: bool) -> torch.Tensor:
    """A network's float output for one (C, S, S) map, batch of one: channels_last input,
    bf16 autocast on a CPU when `bf16`."""
    x = torch.from_numpy(np.ascontiguousarray(local_map, dtype=np.float32))[None].to(device)
    x = x.contiguous(memory_format=torch.channels_last)
    with torch.autocast(device_type=device.type, dtype=torch.bfloat16, enabled=bf16 and device.type == "cpu"):
        out = net(x)
    return out.float()


class ModelDistance:
    """The exported UNet on the CPU (or a given device). bf16 autocast on a CPU with bf16
    kernels about halves the network's latency and leaves the argmax bins practically
    unchanged; on one without them (AVX2 only) it is 8-9x slower than fp32
    (model/precision.py). `bf16` None (the default) takes it where it is native."""

    def __init__(self, net: torch.nn.Module, config, device: str = "cpu", bf16: bool | None = None, bin_value: str = "expected",
                 far_min_prob: float | None = None):
        if bin_value not in BIN_VALUES:
            raise ValueError(f"bin_value must be one of {BIN_VALUES}, got {bin_value!r}")
        check_far_min_prob(far_min_prob)
        self.net, self.config, self.device = net, config, torch.device(device)
        self.bf16 = cpu_bf16_is_native() if bf16 is None else bool(bf16)
        self.bin_value, self.far_min_prob = bin_value, far_min_prob
        self.regression = config.partition_m is None
        self.partition_m = DEFAULT_PARTITION_M if self.regression else validate_partition(config.partition_m)
        self._mids = torch.as_tensor(bin_midpoints_m(self.partition_m), dtype=torch.float32).view(1, -1, 1, 1)
        self.local_size_cells = int(config.local_size_cells)

    @classmethod
    def from_export(cls, folder: str | Path, device: str = "cpu", **kwargs) -> ModelDistance:
        from model.export import load_export  # torch + safetensors only, no Lightning

        net, cfg = load_export(folder, device)
        return cls(net, cfg, device, **kwargs)  # a regression export ignores bin_value

    @torch.inference_mode()
    def raw(self, local_map: np.ndarray) -> torch.Tensor:
        """The network's output for one map: (n_T, n_b, S, S) logits or (n_T, S, S) metres."""
        out = forward_one(self.net, local_map, self.device, self.bf16)
        if self.regression:
            return out[0].clamp(0.0, float(self.config.max_distance_m))
        return self.net.split_targets(out)[0]

    def predict(self, local_map: np.ndarray, local_grid: GridSpec | None = None) -> Prediction:
        n = self.local_size_cells
        if local_map.shape != (len(MAP_CHANNELS), n, n):
            raise ValueError(f"local map of shape {local_map.shape}; the export expects {(len(MAP_CHANNELS), n, n)}")
        out = self.raw(local_map)
        if self.regression:  # far: at or beyond the last finite edge (8 m), i.e. the last bin
            return Prediction(self.partition_m, out.numpy().astype(np.float32))
        return Prediction(self.partition_m, logits=out, mids=self._mids, bin_value=self.bin_value, far_min_prob=self.far_min_prob)


class CompletionDistance:
    """SSCExp's distance source (issue 22): a scene-completion export (model/completion.py)
    completes the local map into unexplored cells; the distance of a cell is its Euclidean
    distance (metres, on the local map) to the nearest cell that the completion (p >= 0.5) or
    the map itself gives the target, +inf when none. With CF on it the agent goes to the
    frontier cell nearest to where the completed map puts the goal: SSCNav's "navigate on
    the completed semantic map", without its confidence head and learned policy."""

    def __init__(self, net: torch.nn.Module, config: dict, device: str = "cpu", bf16: bool | None = None, threshold: float = 0.5):
        self.net, self.config, self.device = net, config, torch.device(device)
        self.bf16 = cpu_bf16_is_native() if bf16 is None else bool(bf16)  # as ModelDistance's
        self.threshold = threshold
        self.partition_m = DEFAULT_PARTITION_M  # "far": at least 8 m from every completed goal cell

    @classmethod
    def from_export(cls, folder: str | Path, device: str = "cpu", **kwargs) -> CompletionDistance:
        from model.completion import load_completion_export

        net, doc = load_completion_export(folder, device)
        return cls(net, doc, device, **kwargs)

    def probabilities(self, local_map: np.ndarray) -> np.ndarray:
        """(6, S, S) float32: the completion's probability of each target per cell."""
        return torch.sigmoid(forward_one(self.net, local_map, self.device, self.bf16))[0].cpu().numpy()

    def predict(self, local_map: np.ndarray, local_grid: GridSpec) -> Prediction:
        p = self.probabilities(local_map)
        seen = np.asarray(local_map[2:2 + p.shape[0]], dtype=bool)  # the targets' own map channels
        value = np.empty(p.shape, np.float32)
        for t in range(p.shape[0]):
            goal = (p[t] >= self.threshold) | seen[t]
            if not goal.any():
                value[t] = np.inf
                continue
            d = cv2.distanceTransform((~goal).astype(np.uint8), cv2.DIST_L2, 5)
            value[t] = d * local_grid.cell_size_m
        return Prediction(self.partition_m, value)

"""The door classifier of DEF (issue 22): a small residual CNN from scratch on the RGB frame,
and its export (config.json + model.safetensors, as the distance model's).

    net, cfg = load_door_export("data/exports/doors")
    p_door = torch.sigmoid(net(rgb_uint8_nhwc))       # (N,) probability that a door is in view

Input: (N, H, W, 3) uint8 frames as the simulator renders them (160 x 120), average-pooled by
`input_downsample` (default 2: 80 x 60), scaled to [0, 1] and normalised per channel.
Network: a 3 x 3 stem of `width` channels at stride 2, three stages of two basic residual
blocks (width, 2 width, 4 width; stride 2 between stages), global average pooling, one
logit. Width 16: 0.18 M parameters. No pretrained weights exist here (nothing can be
downloaded), so it trains from scratch on `distnav door-data` stores (model/train/doors.py).
"""

from __future__ import annotations

import json
from dataclasses import asdict, dataclass
from pathlib import Path

import numpy as np
import torch
from torch import nn
from torch.nn import functional as F

from datagen.stage_cli import require_counts
from model.safe_export import load_safe_export, save_safe_export

__all__ = ["DOOR_EXPORT_FORMAT", "DoorNet", "DoorNetConfig", "door_metrics", "load_door_export", "save_door_export"]

DOOR_EXPORT_FORMAT = "distnav-door-classifier"
_MEAN = (0.45, 0.42, 0.40)
_STD = (0.22, 0.22, 0.22)


@dataclass(frozen=True)
class DoorNetConfig:
    width: int = 16
    input_downsample: int = 2
    height_px: int = 120
    width_px: int = 160

    def __post_init__(self) -> None:
        require_counts(self, "width", "input_downsample", "height_px", "width_px")
        if self.height_px % self.input_downsample or self.width_px % self.input_downsample:
            raise ValueError(f"DoorNetConfig: the frame {self.width_px} x {self.height_px} must divide by input_downsample "
                             f"{self.input_downsample}")


class _Block(nn.Module):
    def __init__(self, c_in: int, c_out: int, stride: int):
        super().__init__()
        self.conv1 = nn.Conv2d(c_in, c_out, 3, stride, 1, bias=False)
        self.bn1 = nn.BatchNorm2d(c_out)
        self.conv2 = nn.Conv2d(c_out, c_out, 3, 1, 1, bias=False)
        self.bn2 = nn.BatchNorm2d(c_out)
        self.skip = (nn.Sequential(nn.Conv2d(c_in, c_out, 1, stride, bias=False), nn.BatchNorm2d(c_out))
                     if stride != 1 or c_in != c_out else nn.Identity())

    def forward(self, x: torch.Tensor) -> torch.Tensor:
        y = F.relu(self.bn1(self.conv1(x)))
        return F.relu(self.bn2(self.conv2(y)) + self.skip(x))


class DoorNet(nn.Module):
    def __init__(self, config: DoorNetConfig | None = None):
        super().__init__()
        self.config = cfg = config or DoorNetConfig()
        w = cfg.width
        self.stem = nn.Sequential(nn.Conv2d(3, w, 3, 2, 1, bias=False), nn.BatchNorm2d(w), nn.ReLU())
        stages, c = [], w
        for k, c_out in enumerate((w, 2 * w, 4 * w)):
            stages += [_Block(c, c_out, 1 if k == 0 else 2), _Block(c_out, c_out, 1)]
            c = c_out
        self.stages = nn.Sequential(*stages)
        self.head = nn.Linear(c, 1)
        self.register_buffer("mean", torch.tensor(_MEAN).view(1, 3, 1, 1), persistent=False)
        self.register_buffer("std", torch.tensor(_STD).view(1, 3, 1, 1), persistent=False)

    def prepare(self, rgb: torch.Tensor) -> torch.Tensor:
        """(N, H, W, 3) uint8 -> (N, 3, H / d, W / d) normalised float."""
        if rgb.ndim != 4 or rgb.shape[-1] != 3 or tuple(rgb.shape[1:3]) != (self.config.height_px, self.config.width_px):
            raise ValueError(f"DoorNet expects (N, {self.config.height_px}, {self.config.width_px}, 3) frames, got {tuple(rgb.shape)}")
        x = rgb.permute(0, 3, 1, 2).float() / 255.0
        if self.config.input_downsample > 1:
            x = F.avg_pool2d(x, self.config.input_downsample)
        return (x - self.mean) / self.std

    def forward(self, rgb: torch.Tensor) -> torch.Tensor:
        """(N,) logits of "a door is in view"."""
        x = self.stages(self.stem(self.prepare(rgb)))
        return self.head(x.mean(dim=(2, 3))).squeeze(1)


def save_door_export(net: DoorNet, folder: str | Path, provenance: dict | None = None) -> Path:
    return save_safe_export(folder, DOOR_EXPORT_FORMAT, net.state_dict(),
                            {"network": asdict(net.config), "provenance": provenance or {}})


def load_door_export(folder: str | Path, device: str = "cpu") -> tuple[DoorNet, dict]:
    """The network in eval mode and its config.json; every error names the file."""
    return load_safe_export(folder, DOOR_EXPORT_FORMAT, "door", DoorNet, DoorNetConfig, device)


def door_metrics(net: DoorNet, rgb: np.ndarray, labels: np.ndarray, threshold: float = 0.5, batch: int = 256) -> dict:
    """Accuracy, precision, recall (at p >= threshold) and counts of a classifier on frames."""
    p = np.concatenate([torch.sigmoid(net(torch.from_numpy(np.ascontiguousarray(rgb[i:i + batch])))).numpy()
                        for i in range(0, len(rgb), batch)]) if len(rgb) else np.zeros(0)
    pred, y = p >= threshold, np.asarray(labels).astype(bool)
    tp = int((pred & y).sum())
    return {"frames": int(len(y)), "positives": int(y.sum()), "accuracy": round(float((pred == y).mean()), 4),
            "precision": round(tp / max(int(pred.sum()), 1), 4), "recall": round(tp / max(int(y.sum()), 1), 4),
            "majority_share": round(float(max(y.mean(), 1 - y.mean())), 4)}


def main(argv: list[str] | None = None, prog: str | None = None) -> None:
    """`distnav door-metrics EXPORT STORE...`: the classifier's accuracy, precision and recall on door-data stores."""
    import argparse

    from datagen.dataset.door_data import open_door_store

    ap = argparse.ArgumentParser(prog=prog, description=main.__doc__)
    ap.add_argument("export", help="a distnav train-doors export folder")
    ap.add_argument("stores", nargs="+", help="door-data stores of held-out houses")
    ap.add_argument("--threshold", type=float, default=0.5, help="p >= threshold counts as 'a door in view' (DEF's 0.5)")
    a = ap.parse_args(argv)
    try:
        net, _ = load_door_export(a.export)
        with torch.inference_mode():
            for store in a.stores:
                root = open_door_store(store)
                print(json.dumps({"store": store, **door_metrics(net, np.asarray(root["rgb"][...]), np.asarray(root["label"][...]),
                                                                 a.threshold)}))
    except (FileNotFoundError, ValueError) as e:
        ap.error(str(e))

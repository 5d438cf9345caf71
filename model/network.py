"""The distance-prediction network: a fully convolutional ResBlock UNet (DESIGN.md section 2).

    net = DistanceUNet(UNetConfig(width=16))
    logits = net(maps)            # (B, 17, 240, 240) -> (B, n_T * n_b, 240, 240)
    net.split_targets(logits)     # -> (B, n_T, n_b, 240, 240): one group of n_b bins per target

A stem, 3 downsampling ResBlocks (240 -> 120 -> 60 -> 30), 3 upsampling ResBlocks that each
concatenate the same-level feature map, and a 1x1 head with n_b x n_T channels, or n_T
for the regression variant (metres). A plain nn.Module: no Lightning here, so the navigator
loads it from an export without training dependencies.

Receptive field. This UNet alone sees 85 x 85 cells (4.2 m), and a trained one draws
most of an output's input gradient from much closer than that
(reports/2026-12-13-context-blocks.md): too little to tell a frontier 4 m from a tv from
one 8 m from it. `context_dilations` adds, at the 1/8 level, one residual block
per dilation (a 3 x 3 convolution of that dilation, then a 1 x 1 one): (2, 4, 8) widens
the field to 309 cells: a cell near the map's centre sees the whole 240-cell map, a corner
cell 150 x 150 cells (7.5 m) of it; for 18 % more arithmetic (5.9 against
5.0 GFLOP per map) and twice the parameters (1.01 M against 0.52 M at width 16). Each
block's last BatchNorm starts at zero, so a network with context blocks added to trained
weights computes at first exactly what those weights did (fine-tuning, model/train/module.py
`init_from`). () is the plain UNet of DESIGN.md (every export before the option).
"""

from __future__ import annotations

from dataclasses import asdict, dataclass

import torch
import torch.nn.functional as F
from torch import nn

UPSAMPLE_MODES = ("bilinear", "nearest")


@dataclass(frozen=True)
class UNetConfig:
    in_channels: int = 17
    num_targets: int = 6
    num_bins: int = 5  # 0: the regression variant (one channel per target, in metres)
    # 16 trains at a useful speed on a CPU (bf16 + channels_last) and has ~0.5 M
    # parameters, a 2 MB export; 32 is several times slower for the same data
    # (`distnav bench train`).
    width: int = 16
    context_dilations: tuple[int, ...] = ()  # residual dilated blocks at 1/8, e.g. (2, 4, 8)
    # How each up level enlarges its input to the skip's size before the concatenation and
    # the ResBlock's 3 x 3 convolutions: "bilinear" (every export before the option) or
    # "nearest" (the resize-convolution: the convolutions that follow learn the
    # interpolation). Nearest trains 13 % faster on this CPU (bf16, channels_last, width 16:
    # 17.2 against 15.2 samples/s, reports/2026-12-17-mp3d-data-and-speed.md).
    upsample: str = "bilinear"

    def __post_init__(self) -> None:
        dil = self.context_dilations
        if not isinstance(dil, (list, tuple)) or any(isinstance(d, bool) or not isinstance(d, int) or d < 1 for d in dil):
            raise ValueError(f"context_dilations must be a list of integers >= 1, got {dil!r}")
        object.__setattr__(self, "context_dilations", tuple(dil))
        if self.in_channels < 1 or self.num_targets < 1:
            raise ValueError(f"in_channels and num_targets must be >= 1, got {self.in_channels}, {self.num_targets}")
        if self.num_bins == 1 or self.num_bins < 0:
            raise ValueError(f"num_bins must be 0 (regression) or >= 2, got {self.num_bins}")
        if self.width < 1:
            raise ValueError(f"width must be >= 1, got {self.width}")
        if self.upsample not in UPSAMPLE_MODES:
            raise ValueError(f"upsample must be one of {UPSAMPLE_MODES}, got {self.upsample!r}")

    @property
    def out_channels(self) -> int:
        return self.num_targets * (self.num_bins or 1)

    def to_dict(self) -> dict:
        return asdict(self)


class ResBlock(nn.Module):
    """conv3x3-BN-ReLU-conv3x3-BN plus a (projected) skip, then ReLU; stride 2 downsamples."""

    def __init__(self, cin: int, cout: int, stride: int = 1):
        super().__init__()
        self.conv1 = nn.Conv2d(cin, cout, 3, stride, 1, bias=False)
        self.bn1 = nn.BatchNorm2d(cout)
        self.conv2 = nn.Conv2d(cout, cout, 3, 1, 1, bias=False)
        self.bn2 = nn.BatchNorm2d(cout)
        self.stride = stride
        self.skip = None
        if stride != 1 or cin != cout:
            # a 1x1 conv with stride 1 on the subsampled input, the same as stride 2: torch
            # 2.13's CPU backward of a strided 1x1 conv in channels_last with < 16 input
            # channels corrupts memory (double free / segfault, e.g. width 4 or 8)
            self.skip = nn.Sequential(nn.Conv2d(cin, cout, 1, 1, bias=False), nn.BatchNorm2d(cout))

    def forward(self, x: torch.Tensor) -> torch.Tensor:
        y = F.relu(self.bn1(self.conv1(x)))
        y = self.bn2(self.conv2(y))
        if self.skip is None:
            return F.relu(y + x)
        s = self.stride
        return F.relu(y + self.skip(x[..., ::s, ::s] if s != 1 else x))


class ContextBlock(nn.Module):
    """x + BN(conv1x1(ReLU(BN(conv3x3 of `dilation`(x))))), the last BN's scale at zero:
    the identity until trained (see the module docstring)."""

    def __init__(self, channels: int, dilation: int):
        super().__init__()
        self.conv1 = nn.Conv2d(channels, channels, 3, 1, dilation, dilation=dilation, bias=False)
        self.bn1 = nn.BatchNorm2d(channels)
        self.conv2 = nn.Conv2d(channels, channels, 1, bias=False)
        self.bn2 = nn.BatchNorm2d(channels)
        nn.init.zeros_(self.bn2.weight)

    def forward(self, x: torch.Tensor) -> torch.Tensor:
        return F.relu(x + self.bn2(self.conv2(F.relu(self.bn1(self.conv1(x))))))


class DistanceUNet(nn.Module):
    def __init__(self, config: UNetConfig | None = None):
        super().__init__()
        self.config = cfg = config or UNetConfig()
        w = cfg.width
        self.stem = nn.Sequential(nn.Conv2d(cfg.in_channels, w, 3, 1, 1, bias=False), nn.BatchNorm2d(w), nn.ReLU())
        self.down1 = ResBlock(w, 2 * w, stride=2)  # 1/2
        self.down2 = ResBlock(2 * w, 4 * w, stride=2)  # 1/4
        self.down3 = ResBlock(4 * w, 8 * w, stride=2)  # 1/8
        self.context = nn.Sequential(*(ContextBlock(8 * w, d) for d in cfg.context_dilations))
        self.up3 = ResBlock(8 * w + 4 * w, 4 * w)  # back to 1/4, with down2's features
        self.up2 = ResBlock(4 * w + 2 * w, 2 * w)  # 1/2, with down1's
        self.up1 = ResBlock(2 * w + w, w)  # full size, with the stem's
        self.head = nn.Conv2d(w, cfg.out_channels, 1)

    def _up(self, x: torch.Tensor, like: torch.Tensor) -> torch.Tensor:
        # to the skip's exact size, so odd map sizes work too
        if self.config.upsample == "nearest":
            up = F.interpolate(x, size=like.shape[-2:], mode="nearest")
        else:
            up = F.interpolate(x, size=like.shape[-2:], mode="bilinear", align_corners=False)
        return torch.cat([up, like], 1)

    def features(self, x: torch.Tensor) -> torch.Tensor:
        """Everything but the head: (B, width, H, W), what the 1 x 1 head reads per cell."""
        s0 = self.stem(x)
        s1 = self.down1(s0)
        s2 = self.down2(s1)
        s3 = self.context(self.down3(s2))
        u = self.up3(self._up(s3, s2))
        u = self.up2(self._up(u, s1))
        return self.up1(self._up(u, s0))

    def forward(self, x: torch.Tensor) -> torch.Tensor:
        return self.head(self.features(x))

    def head_at(self, cell_features: torch.Tensor) -> torch.Tensor:
        """The head on gathered cells: (N, width) features -> (N, n_T, n_b) logits, or (N, n_T)
        metres for regression; the same numbers as the 1 x 1 head's output at those cells
        (training computes its loss on B_exp's cells alone, so the head and its gradient
        need not cover the whole map)."""
        cfg = self.config
        out = F.linear(cell_features, self.head.weight.flatten(1), self.head.bias)
        return out if cfg.num_bins == 0 else out.view(len(out), cfg.num_targets, cfg.num_bins)

    def split_targets(self, out: torch.Tensor) -> torch.Tensor:
        """(B, n_T * n_b, H, W) -> (B, n_T, n_b, H, W); regression: (B, n_T, H, W) as is."""
        cfg = self.config
        if cfg.num_bins == 0:
            return out
        b, _, h, w = out.shape
        return out.view(b, cfg.num_targets, cfg.num_bins, h, w)

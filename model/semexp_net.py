"""SemExp's global policy network (Chaplot et al. 2020, `Goal_Oriented_Semantic_Policy` of
its public code; reports/2026-12-17-semexp-reading.md section 2), and its export
(config.json + model.safetensors, model/safe_export.py).

    net, doc = load_semexp_export("data/exports/semexp")
    mean, value = net(maps, orientation, goal)     # (N, 2) pre-sigmoid goal, (N,) value

Input: `maps` (N, C, S, S) in [0, 1] (C = 23 for distnav: 4 local + 4 pooled global + 15
semantic channels, navigator/agent/semexp.py; S = 240 cells), `orientation` (N,) ints in
0..71 (5-degree heading bins), `goal` (N,) ints in 0..5 (the target category).
Trunk, as SemExp's: MaxPool 2, then conv 3 x 3 C -> 32, pool, 32 -> 64, pool, 64 -> 128,
pool, 128 -> 64, 64 -> 32 (ReLU after each), flattened (S/16)^2 x 32; embeddings of the
orientation (72 x 8) and goal (6 x 8) appended; linear -> 256, linear -> 256 (ReLU).
Heads: the Gaussian mean (256 -> 2), a state-independent log-std, the value (256 -> 1).
The goal cell is sigmoid(sample) x S (navigator/agent/semexp.py, `goal_cell`).

The same trunk is the features extractor of the stable-baselines3 PPO policy
(navigator/rl/policy.py); the export holds its weights under this module's names.
"""

from __future__ import annotations

from dataclasses import asdict, dataclass
from pathlib import Path

import torch
from torch import nn

from datagen.stage_cli import require_counts
from model.safe_export import load_safe_export, save_safe_export

__all__ = ["SEMEXP_EXPORT_FORMAT", "SemExpNet", "SemExpNetConfig", "SemExpTrunk", "load_semexp_export", "save_semexp_export"]

SEMEXP_EXPORT_FORMAT = "distnav-semexp-policy"


@dataclass(frozen=True)
class SemExpNetConfig:
    in_channels: int = 23
    map_size_cells: int = 240
    orientations: int = 72
    goals: int = 6
    embedding_dim: int = 8
    hidden: int = 256

    def __post_init__(self) -> None:
        require_counts(self, "in_channels", "map_size_cells", "orientations", "goals", "embedding_dim", "hidden")
        if self.map_size_cells < 16:
            raise ValueError(f"SemExpNetConfig.map_size_cells must be >= 16 (four 2 x 2 pools), got {self.map_size_cells}")

    @property
    def flat_size(self) -> int:
        return (self.map_size_cells // 16) ** 2 * 32


class SemExpTrunk(nn.Module):
    """Maps, orientation and goal -> `hidden` features, shared by the actor and the critic."""

    def __init__(self, config: SemExpNetConfig):
        super().__init__()
        self.config = c = config
        widths = (c.in_channels, 32, 64, 128)
        layers: list[nn.Module] = [nn.MaxPool2d(2)]
        for a, b in zip(widths[:-1], widths[1:]):
            layers += [nn.Conv2d(a, b, 3, 1, 1), nn.ReLU(), nn.MaxPool2d(2)]
        layers += [nn.Conv2d(128, 64, 3, 1, 1), nn.ReLU(), nn.Conv2d(64, 32, 3, 1, 1), nn.ReLU(), nn.Flatten()]
        self.conv = nn.Sequential(*layers)
        self.orientation_emb = nn.Embedding(c.orientations, c.embedding_dim)
        self.goal_emb = nn.Embedding(c.goals, c.embedding_dim)
        self.linear1 = nn.Linear(c.flat_size + 2 * c.embedding_dim, c.hidden)
        self.linear2 = nn.Linear(c.hidden, c.hidden)

    def forward(self, maps: torch.Tensor, orientation: torch.Tensor, goal: torch.Tensor) -> torch.Tensor:
        c = self.config
        if maps.shape[1:] != (c.in_channels, c.map_size_cells, c.map_size_cells):
            raise ValueError(f"SemExp maps of shape {tuple(maps.shape[1:])}, expected "
                             f"{(c.in_channels, c.map_size_cells, c.map_size_cells)}")
        x = self.conv(maps.float())
        x = torch.cat([x, self.orientation_emb(orientation.long()), self.goal_emb(goal.long())], dim=1)
        return torch.relu(self.linear2(torch.relu(self.linear1(x))))


class SemExpNet(nn.Module):
    """The trunk with SemExp's heads: the Gaussian mean of the (pre-sigmoid) goal, its
    state-independent log-std, and the value."""

    def __init__(self, config: SemExpNetConfig | None = None):
        super().__init__()
        self.config = config or SemExpNetConfig()
        self.trunk = SemExpTrunk(self.config)
        self.action_net = nn.Linear(self.config.hidden, 2)
        self.value_net = nn.Linear(self.config.hidden, 1)
        self.log_std = nn.Parameter(torch.zeros(2))

    def forward(self, maps: torch.Tensor, orientation: torch.Tensor, goal: torch.Tensor) -> tuple[torch.Tensor, torch.Tensor]:
        h = self.trunk(maps, orientation, goal)
        return self.action_net(h), self.value_net(h).squeeze(-1)


def save_semexp_export(net: SemExpNet, folder: str | Path, provenance: dict | None = None) -> Path:
    """Write `net` as a SemExp policy export (the weights safetensors, config.json)."""
    return save_safe_export(folder, SEMEXP_EXPORT_FORMAT, net.state_dict(),
                            {"network": asdict(net.config), "provenance": provenance or {}})


def load_semexp_export(folder: str | Path, device: str = "cpu") -> tuple[SemExpNet, dict]:
    """The policy of a SemExp export, in eval mode, and its config.json; errors name the file."""
    return load_safe_export(folder, SEMEXP_EXPORT_FORMAT, "SemExp policy", SemExpNet, SemExpNetConfig, device)

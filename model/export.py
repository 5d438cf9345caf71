"""Exported models: a folder with `config.json` and `model.safetensors` (no pickle).

    save_export(net, "data/exports/default", partition_m=(1, 2, 4, 8, inf), metrics={...})
    net, cfg = load_export("data/exports/shipped")      # no Lightning needed

config.json holds everything needed to rebuild and use the network: format version, the
architecture (UNetConfig), the distance partition (or regression with its maximum), the
category and map-channel order, the map and camera parameters the inputs were made with,
and the spec of the distnav that saved it (datagen.spec); plus provenance (training
command, metrics) for the reader. `load_export` compares the recorded spec and those fields
(an export older than the recorded spec: the fields alone) with the running spec.
"""

from __future__ import annotations

import json
import math
from dataclasses import asdict, dataclass, field
from pathlib import Path
from typing import Any

import torch
from safetensors.torch import load_file, save_file

from datagen.spec import SPEC, check_spec
from datagen.world.bins import validate_partition
from datagen.world.categories import MAP_CHANNELS, TARGET_CATEGORIES
from model.network import DistanceUNet, UNetConfig

EXPORT_FORMAT = "distnav-export"
EXPORT_VERSION = 1


@dataclass(frozen=True)
class ExportConfig:
    network: UNetConfig
    partition_m: tuple[float, ...] | None  # None: the regression variant
    max_distance_m: float = 12.0  # regression: predictions are in [0, max]
    target_categories: tuple[str, ...] = TARGET_CATEGORIES
    map_channels: tuple[str, ...] = MAP_CHANNELS
    cell_size_m: float = SPEC.map.cell_size_m
    local_size_cells: int = SPEC.map.local_size_cells
    frontier_radius_m: float = SPEC.map.frontier_radius_m  # the B_exp of the training loss
    camera: dict = field(default_factory=lambda: asdict(SPEC.camera))
    spec: dict | None = field(default_factory=SPEC.to_json)  # None: an export older than the recorded spec
    provenance: dict = field(default_factory=dict)

    def __post_init__(self) -> None:
        if self.partition_m is None:
            if self.network.num_bins != 0:
                raise ValueError(f"a regression export needs num_bins 0, the network has {self.network.num_bins}")
        else:
            p = validate_partition(self.partition_m)
            if len(p) != self.network.num_bins:
                raise ValueError(f"partition {list(p)} has {len(p)} bins, the network {self.network.num_bins}")
        if self.network.num_targets != len(self.target_categories):
            raise ValueError("network num_targets does not match target_categories")
        if self.network.in_channels != len(self.map_channels):
            raise ValueError("network in_channels does not match map_channels")
        if self.spec is not None and not isinstance(self.spec, dict):
            raise ValueError(f"spec must be a dict (datagen.spec.Spec.to_json), got {type(self.spec).__name__}")

    def spec_fields(self) -> dict[str, Any]:
        """The export's own map, category and camera fields, by their dotted path in the spec
        (the frontier radius is a training setting, not checked)."""
        return {
            "map.cell_size_m": self.cell_size_m, "map.local_size_cells": self.local_size_cells,
            "categories.targets": list(self.target_categories), "categories.map_channels": list(self.map_channels),
            **{f"camera.{k}": v for k, v in self.camera.items()},
        }

    def check_spec(self, where: str) -> None:
        """ValueError naming `where` and every field where this export and the running spec differ."""
        check_spec(self.spec, where, fields=self.spec_fields())

    def to_json(self) -> dict:
        d = asdict(self)
        if not d["network"]["context_dilations"]:  # a plain UNet: the config.json older readers know
            del d["network"]["context_dilations"]
        d["partition_m"] = None if self.partition_m is None else [("inf" if math.isinf(e) else e) for e in self.partition_m]
        if d["spec"] is None:
            del d["spec"]
        return {"format": EXPORT_FORMAT, "format_version": EXPORT_VERSION, **d}

    @classmethod
    def from_json(cls, d: dict, where: str = "config.json") -> ExportConfig:
        if d.get("format") != EXPORT_FORMAT:
            raise ValueError(f"{where}: not a distnav export (format = {d.get('format')!r})")
        if d.get("format_version") != EXPORT_VERSION:
            raise ValueError(f"{where}: export format_version {d.get('format_version')!r}; this distnav reads {EXPORT_VERSION}")
        if "partition_m" not in d:
            raise ValueError(f"{where}: no partition_m (a list of bin edges, or null for regression)")
        try:
            net = UNetConfig(**d["network"])  # exports before context_dilations: the plain UNet
            part = d["partition_m"]
            part = None if part is None else tuple(float(e) for e in part)
            return cls(
                network=net, partition_m=part, max_distance_m=float(d.get("max_distance_m", 12.0)),
                target_categories=tuple(d["target_categories"]), map_channels=tuple(d["map_channels"]),
                cell_size_m=float(d["cell_size_m"]), local_size_cells=int(d["local_size_cells"]),
                frontier_radius_m=float(d.get("frontier_radius_m", SPEC.map.frontier_radius_m)), camera=dict(d.get("camera", {})),
                spec=d.get("spec"), provenance=dict(d.get("provenance", {})),
            )
        except (KeyError, TypeError, ValueError) as e:
            raise ValueError(f"{where}: {e}") from e


def save_export(net: DistanceUNet, folder: str | Path, config: ExportConfig) -> Path:
    folder = Path(folder)
    folder.mkdir(parents=True, exist_ok=True)
    if asdict(net.config) != asdict(config.network):
        raise ValueError("the network's config differs from the export config's")
    state = {k: v.detach().cpu().contiguous() for k, v in net.state_dict().items()}
    save_file(state, str(folder / "model.safetensors"), metadata={"format": EXPORT_FORMAT})
    (folder / "config.json").write_text(json.dumps(config.to_json(), indent=2))
    return folder


def load_export(folder: str | Path, device: str | torch.device = "cpu") -> tuple[DistanceUNet, ExportConfig]:
    """The network in eval mode and its config; clear errors for anything inconsistent."""
    folder = Path(folder)
    cfg_path, w_path = folder / "config.json", folder / "model.safetensors"
    missing = [p.name for p in (cfg_path, w_path) if not p.is_file()]
    if missing:
        raise FileNotFoundError(f"export {folder}: missing {' and '.join(missing)}")
    try:
        raw = json.loads(cfg_path.read_text())
    except json.JSONDecodeError as e:
        raise ValueError(f"{cfg_path}: not valid JSON ({e})") from e
    cfg = ExportConfig.from_json(raw, str(cfg_path))
    cfg.check_spec(str(cfg_path))
    net = DistanceUNet(cfg.network)
    state = load_file(str(w_path), device=str(device))
    own = net.state_dict()
    missing, unexpected = sorted(set(own) - set(state)), sorted(set(state) - set(own))
    wrong = sorted(k for k in set(own) & set(state) if own[k].shape != state[k].shape)
    if missing or unexpected or wrong:
        detail = "; ".join(
            f"{label}: {names[:4]}{' ...' if len(names) > 4 else ''}"
            for label, names in (("missing", missing), ("unexpected", unexpected), ("wrong shape", wrong)) if names
        )
        raise ValueError(f"{w_path} does not match the architecture in {cfg_path.name} ({detail})")
    net.load_state_dict(state)
    return net.to(device).eval(), cfg

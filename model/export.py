"""Exported models: a folder with `config.json` and `model.safetensors` (no pickle).

    save_export(net, "data/exports/default", ExportConfig(network=net.config, partition_m=(1, 2, 4, 8, inf)))
    net, cfg = load_export("data/exports/mp3d")         # no Lightning needed

config.json holds everything needed to rebuild and use the network: format version, the
architecture (UNetConfig), the distance partition (or regression with its maximum), the
category and map-channel order, the map and camera parameters the inputs were made with,
and the spec of the distnav that saved it (datagen.spec); plus provenance (training
command, metrics) for the reader, and the sha256 of model.safetensors. The weights file
records in its metadata the fields of config.json that give the weights their meaning
(`MEANING_FIELDS`), so a config.json edited after the save is told from the one written
with the weights.

`load_export` checks, in this order, each with an error naming the file: both files
present; config.json valid JSON with every field present and of its type (named by field);
the recorded spec and the export's own map, category and camera fields against the running
spec, in one call (ExportConfig.check_spec, datagen.spec.check_spec; an export older than
the recorded spec: the fields alone); model.safetensors readable (a truncated or corrupt
file names itself) and of the recorded sha256; its tensors those of the architecture; the
meaning fields as the weights recorded them. Exports older than the sha256 and the
weights' record (data/exports/shipped) skip those two checks.
"""

from __future__ import annotations

import hashlib
import json
import math
from dataclasses import asdict, dataclass, field, fields
from pathlib import Path
from typing import Any

import torch
from safetensors import SafetensorError, safe_open
from safetensors.torch import save_file

from datagen.spec import SPEC, check_spec
from datagen.world.bins import validate_partition
from datagen.world.categories import MAP_CHANNELS, TARGET_CATEGORIES
from model.network import DistanceUNet, UNetConfig

EXPORT_FORMAT = "distnav-export"
EXPORT_VERSION = 1
# config.json fields that give the weights their meaning, recorded with the weights too
MEANING_FIELDS = ("network", "partition_m", "max_distance_m", "target_categories", "map_channels",
                  "cell_size_m", "local_size_cells", "camera")
WEIGHTS_METADATA_KEY = "distnav_config"  # model.safetensors metadata: json of MEANING_FIELDS
_NETWORK_INTS = ("in_channels", "num_targets", "num_bins", "width")  # required in config.json's network
_ABSENT = object()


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
            object.__setattr__(self, "partition_m", p)  # floats, as config.json reads back
            if len(p) != self.network.num_bins:
                raise ValueError(f"partition {list(p)} has {len(p)} bins, the network {self.network.num_bins}")
        if self.network.num_targets != len(self.target_categories):
            raise ValueError("network num_targets does not match target_categories")
        if self.network.in_channels != len(self.map_channels):
            raise ValueError("network in_channels does not match map_channels")
        if self.spec is not None and not isinstance(self.spec, dict):
            raise ValueError(f"spec must be a dict (datagen.spec.Spec.to_json), got {type(self.spec).__name__}")
        if not isinstance(self.camera, dict):
            raise ValueError(f"camera must be a dict of datagen.spec.CameraSpec fields, got {type(self.camera).__name__}")

    def spec_fields(self) -> dict[str, Any]:
        """The export's own map, category and camera fields, by their dotted path in the spec
        (the frontier radius is a training setting, not checked)."""
        return {
            "map.cell_size_m": self.cell_size_m, "map.local_size_cells": self.local_size_cells,
            "categories.targets": list(self.target_categories), "categories.map_channels": list(self.map_channels),
            **{f"camera.{k}": v for k, v in self.camera.items()},
        }

    def check_spec(self, where: str) -> None:
        """ValueError naming `where` and every field where this export (its recorded spec,
        and its own fields, the camera whole: a camera field it lacks is a difference too)
        and the running spec differ."""
        check_spec(self.spec, where, fields=self.spec_fields(), whole=("camera",))

    def to_json(self) -> dict:
        d = asdict(self)
        if not d["network"]["context_dilations"]:  # a plain UNet: the config.json older readers know
            del d["network"]["context_dilations"]
        if d["network"]["upsample"] == "bilinear":  # likewise: every export before the option
            del d["network"]["upsample"]
        d["partition_m"] = None if self.partition_m is None else [("inf" if math.isinf(e) else e) for e in self.partition_m]
        if d["spec"] is None:
            del d["spec"]
        return {"format": EXPORT_FORMAT, "format_version": EXPORT_VERSION, **d}

    def meaning(self) -> dict:
        """The MEANING_FIELDS of to_json, in JSON form (what the weights file records)."""
        d = self.to_json()
        return json.loads(json.dumps({k: d[k] for k in MEANING_FIELDS}))

    @classmethod
    def from_json(cls, d: dict, where: str = "config.json") -> ExportConfig:
        """The config of a parsed config.json; a missing field, a value of the wrong type or
        an inconsistent one is a ValueError naming `where` and the field."""
        if not isinstance(d, dict):
            raise ValueError(f"{where}: not a distnav export (a JSON object expected, got {type(d).__name__})")
        if d.get("format") != EXPORT_FORMAT:
            raise ValueError(f"{where}: not a distnav export (format = {d.get('format')!r})")
        if d.get("format_version") != EXPORT_VERSION:
            raise ValueError(f"{where}: export format_version {d.get('format_version')!r}; this distnav reads {EXPORT_VERSION}")
        r = _Reader(d, where)
        net = r.network()  # exports before context_dilations: the plain UNet
        part = r.get("partition_m", "a list of bin edges, or null for regression", lambda v: v is None or isinstance(v, list))
        if part is not None:
            part = tuple(r.edge(e) for e in part)
        spec = r.get("spec", "an object (datagen.spec.Spec.to_json)", lambda v: isinstance(v, dict), None)
        try:
            return cls(
                network=net, partition_m=part, max_distance_m=r.number("max_distance_m", 12.0),
                target_categories=r.names("target_categories"), map_channels=r.names("map_channels"),
                cell_size_m=r.number("cell_size_m"), local_size_cells=r.integer("local_size_cells"),
                frontier_radius_m=r.number("frontier_radius_m", SPEC.map.frontier_radius_m),
                camera=dict(r.get("camera", "an object of datagen.spec.CameraSpec fields", lambda v: isinstance(v, dict))),
                spec=spec, provenance=dict(r.get("provenance", "an object", lambda v: isinstance(v, dict), {})),
            )
        except ValueError as e:
            if str(e).startswith(where):
                raise
            raise ValueError(f"{where}: {e}") from e


class _Reader:
    """Typed fields of a config.json, each error naming the file and the field."""

    def __init__(self, d: dict, where: str):
        self.d, self.where = d, where

    def get(self, name: str, what: str, ok, default: Any = _ABSENT, section: str | None = None) -> Any:
        """Field `name` (of the object field `section`, if given), checked by `ok`."""
        d, path = (self.d, name) if section is None else (self.d[section], f"{section}.{name}")
        if name not in d:
            if default is not _ABSENT:
                return default
            raise ValueError(f"{self.where}: missing field {path!r} ({what})")
        v = d[name]
        if not ok(v):
            r = repr(v)
            raise ValueError(f"{self.where}: field {path!r} must be {what}, got {type(v).__name__} {r[:80]}")
        return v

    def number(self, name: str, default: Any = _ABSENT) -> float:
        return float(self.get(name, "a number", _is_number, default))

    def integer(self, name: str) -> int:
        return self.get(name, "an integer", _is_int)

    def names(self, name: str) -> tuple[str, ...]:
        ok = lambda v: isinstance(v, list) and all(isinstance(x, str) for x in v)  # noqa: E731
        return tuple(self.get(name, "a list of names", ok))

    def edge(self, e) -> float:
        if _is_number(e) or e in ("inf", "Infinity"):
            return float(e)
        raise ValueError(f"{self.where}: field 'partition_m' must hold numbers (the last \"inf\"), got {e!r}")

    def network(self) -> UNetConfig:
        net = self.get("network", "an object of model.network.UNetConfig fields", lambda v: isinstance(v, dict))
        known = {f.name for f in fields(UNetConfig)}
        unknown = sorted(set(net) - known)
        if unknown:
            raise ValueError(f"{self.where}: field 'network' has unknown keys {unknown}; a UNetConfig has {sorted(known)}")
        for k in _NETWORK_INTS:
            self.get(k, "an integer", _is_int, section="network")
        ok = lambda v: isinstance(v, list) and all(_is_int(x) for x in v)  # noqa: E731
        self.get("context_dilations", "a list of integers", ok, [], section="network")
        self.get("upsample", "a string", lambda v: isinstance(v, str), "bilinear", section="network")
        try:
            return UNetConfig(**net)
        except ValueError as e:
            raise ValueError(f"{self.where}: field 'network': {e}") from e


def _is_number(v) -> bool:
    return isinstance(v, (int, float)) and not isinstance(v, bool)


def _is_int(v) -> bool:
    return isinstance(v, int) and not isinstance(v, bool)


def _sha256(path: Path) -> str:
    with open(path, "rb") as f:
        return hashlib.file_digest(f, "sha256").hexdigest()


def save_export(net: DistanceUNet, folder: str | Path, config: ExportConfig) -> Path:
    folder = Path(folder)
    if asdict(net.config) != asdict(config.network):
        raise ValueError("the network's config differs from the export config's")
    folder.mkdir(parents=True, exist_ok=True)
    state = {k: v.detach().cpu().contiguous() for k, v in net.state_dict().items()}
    w_path = folder / "model.safetensors"
    meta = {"format": EXPORT_FORMAT, WEIGHTS_METADATA_KEY: json.dumps(config.meaning())}
    save_file(state, str(w_path), metadata=meta)
    d = config.to_json()
    d = {"format": d.pop("format"), "format_version": d.pop("format_version"), "weights_sha256": _sha256(w_path), **d}
    (folder / "config.json").write_text(json.dumps(d, indent=2))
    return folder


def _read_config(cfg_path: Path) -> dict:
    try:
        return json.loads(cfg_path.read_text())
    except (json.JSONDecodeError, UnicodeDecodeError) as e:
        raise ValueError(f"{cfg_path}: not valid JSON ({e})") from e


def _read_weights(w_path: Path, device: str) -> tuple[dict[str, torch.Tensor], dict[str, str]]:
    """The tensors and metadata of a safetensors file; a truncated or corrupt one is a
    ValueError naming it."""
    try:
        with safe_open(str(w_path), framework="pt", device=device) as f:
            return {k: f.get_tensor(k) for k in f.keys()}, dict(f.metadata() or {})
    except (SafetensorError, OSError, RuntimeError) as e:
        size = w_path.stat().st_size
        raise ValueError(f"{w_path}: not a readable safetensors file ({size} bytes; truncated or corrupt?): {e}") from e


def _meaning_differences(cfg: ExportConfig, meta: dict[str, str], w_path: Path) -> list[str]:
    """Where config.json's meaning fields differ from those the weights were saved with
    (none for weights that recorded none: older exports)."""
    if WEIGHTS_METADATA_KEY not in meta:
        return []
    try:
        saved = json.loads(meta[WEIGHTS_METADATA_KEY])
    except json.JSONDecodeError as e:
        raise ValueError(f"{w_path}: its metadata {WEIGHTS_METADATA_KEY!r} is not valid JSON ({e})") from e
    ours = cfg.meaning()
    return [f"{k}: config.json {ours.get(k)!r}, the weights' {saved.get(k)!r}"
            for k in sorted(set(ours) | set(saved)) if ours.get(k) != saved.get(k)]


def load_export(folder: str | Path, device: str | torch.device = "cpu") -> tuple[DistanceUNet, ExportConfig]:
    """The network in eval mode and its config; every check of the module docstring, each
    error naming the file."""
    folder = Path(folder)
    cfg_path, w_path = folder / "config.json", folder / "model.safetensors"
    missing = [p.name for p in (cfg_path, w_path) if not p.is_file()]
    if missing:
        raise FileNotFoundError(f"export {folder}: missing {' and '.join(missing)}")
    raw = _read_config(cfg_path)
    cfg = ExportConfig.from_json(raw, str(cfg_path))
    cfg.check_spec(str(cfg_path))
    state, meta = _read_weights(w_path, str(device))
    recorded = raw.get("weights_sha256")
    if recorded is not None and recorded != (actual := _sha256(w_path)):
        raise ValueError(
            f"{w_path}: sha256 {actual} differs from the {recorded} recorded in {cfg_path.name}: the file is "
            "corrupt, or the two files are not from one save_export"
        )
    net = DistanceUNet(cfg.network)
    own = net.state_dict()
    missing, unexpected = sorted(set(own) - set(state)), sorted(set(state) - set(own))
    wrong = sorted(k for k in set(own) & set(state) if own[k].shape != state[k].shape)
    if missing or unexpected or wrong:
        detail = "; ".join(
            f"{label}: {names[:4]}{' ...' if len(names) > 4 else ''}"
            for label, names in (("missing", missing), ("unexpected", unexpected), ("wrong shape", wrong)) if names
        )
        raise ValueError(f"{w_path} does not match the architecture in {cfg_path.name} ({detail})")
    diffs = _meaning_differences(cfg, meta, w_path)
    if diffs:
        raise ValueError(f"{cfg_path} is not the config the weights in {w_path.name} were saved with (edited since?): "
                         + "; ".join(diffs))
    net.load_state_dict(state)
    return net.to(device).eval(), cfg

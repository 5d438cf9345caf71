"""The dataset format: a Zarr v3 store of (local semantic map, ground-truth distance) pairs.

Layout (format version 1):

    <store>/zarr.json            root attributes: format, format_version, spec (datagen.spec
                                 to_json), map and category parameters, generator version,
                                 the data-generation config
    maps        (N, 15300) uint8 the 17 x 240 x 240 boolean local map, bit-packed
                                 (np.packbits over the flattened map, channel-major)
    window_rc   (N, 2) int32     the local map's (row, col) origin in its house's GT grid
    agent_rc    (N, 2) float32   the agent's continuous (row, col) in the local map
    pose        (N, 3) float32   the agent's world pose: x_m, y_m, heading_deg
    house       (N,) int64       house seed (the key of gt/<seed>)
    episode     (N,) int64       episode id, unique in the store
    step        (N,) int32       the episode step the sample was taken at
    complete    (S,) bool        shard s is fully written (one chunk per shard: workers
                                 never write the same object)
    gt/<seed>   (6, H, W) float16 continuous ground-truth distance (m, +inf unreachable)
                                 of one house on its lattice-aligned grid; attributes:
                                 grid origin and cell size

Every per-sample array is chunked by one sample and sharded by `samples_per_shard`
(Zarr's sharding codec, zstd inside), so shard s holds samples [s*S, (s+1)*S) and is written
by one worker in one go. A shard counts only once `complete[s]` is set, after all its
arrays (and its house's GT) are written: a killed run leaves at worst a shard that is not
complete, which the next run rewrites whole, and readers never see it.

Continuous distances are kept, not bins, so every partition and the regression variant
train from the same data. `open_store` compares the recorded spec (or, in a store made
before the spec was recorded, its map and category attributes) with the running one
(datagen.spec.check_spec). `local_gt(store, i)` crops a sample's GT from its house grid
(+inf outside), so readers never handle the window themselves.
"""

from __future__ import annotations

import json
from dataclasses import dataclass
from pathlib import Path

import numpy as np
import zarr
from zarr.codecs import ZstdCodec

from datagen.spec import SPEC, check_spec
from datagen.world.categories import MAP_CHANNELS, NUM_MAP_CHANNELS, TARGET_CATEGORIES

FORMAT = "distnav-dataset"
FORMAT_VERSION = 1
_ZSTD = ZstdCodec(level=5)
# root attributes older than the recorded spec, and where each sits in it
_SPEC_ATTRS = {
    "cell_size_m": "map.cell_size_m", "local_size_cells": "map.local_size_cells",
    "map_channels": "categories.map_channels", "target_categories": "categories.targets",
}


@dataclass(frozen=True)
class StoreLayout:
    """The shape parameters a store is created with (recorded in its attributes)."""

    num_shards: int
    samples_per_shard: int
    local_size_cells: int = SPEC.map.local_size_cells
    cell_size_m: float = SPEC.map.cell_size_m

    def __post_init__(self) -> None:
        if self.num_shards < 1 or self.samples_per_shard < 1:
            raise ValueError(f"num_shards and samples_per_shard must be >= 1, got {self.num_shards}, {self.samples_per_shard}")

    @property
    def num_samples(self) -> int:
        return self.num_shards * self.samples_per_shard

    @property
    def packed_bytes(self) -> int:
        return NUM_MAP_CHANNELS * self.local_size_cells**2 // 8


def _per_sample(root: zarr.Group, name: str, layout: StoreLayout, tail: tuple[int, ...], dtype) -> None:
    n, s = layout.num_samples, layout.samples_per_shard
    root.create_array(
        name, shape=(n, *tail), chunks=(1, *tail), shards=(s, *tail), dtype=dtype,
        compressors=_ZSTD, fill_value=0,
    )


def create_store(path: str | Path, layout: StoreLayout, attrs: dict) -> zarr.Group:
    """A new, empty store. `attrs` (generator version, config, seeds) go into the root, with
    the running spec; a layout whose map differs from the spec is refused."""
    fields = {"map.cell_size_m": layout.cell_size_m, "map.local_size_cells": layout.local_size_cells}
    check_spec(None, f"the layout of store {path}", fields=fields)
    root = zarr.open_group(str(path), mode="w-", zarr_format=3)
    root.attrs.update(
        {
            "format": FORMAT,
            "format_version": FORMAT_VERSION,
            "spec": SPEC.to_json(),
            "map_channels": list(MAP_CHANNELS),
            "target_categories": list(TARGET_CATEGORIES),
            "local_size_cells": layout.local_size_cells,
            "cell_size_m": layout.cell_size_m,
            "num_shards": layout.num_shards,
            "samples_per_shard": layout.samples_per_shard,
            **attrs,
        }
    )
    _per_sample(root, "maps", layout, (layout.packed_bytes,), "uint8")
    _per_sample(root, "window_rc", layout, (2,), "int32")
    _per_sample(root, "agent_rc", layout, (2,), "float32")
    _per_sample(root, "pose", layout, (3,), "float32")
    _per_sample(root, "house", layout, (), "int64")
    _per_sample(root, "episode", layout, (), "int64")
    _per_sample(root, "step", layout, (), "int32")
    root.create_array("complete", shape=(layout.num_shards,), chunks=(1,), dtype="bool", fill_value=False)
    root.create_group("gt")
    return root


def open_store(path: str | Path, mode: str = "r") -> zarr.Group:
    """Open a distnav store, checking that it is one, of this format version and spec."""
    p = str(path)
    try:
        root = zarr.open_group(p, mode=mode)
    except (FileNotFoundError, zarr.errors.GroupNotFoundError) as e:  # type: ignore[attr-defined]
        raise FileNotFoundError(f"no Zarr store at {p}") from e
    fmt = root.attrs.get("format")
    if fmt != FORMAT:
        raise ValueError(f"{p} is not a distnav dataset (attribute format = {fmt!r}, expected {FORMAT!r})")
    ver = root.attrs.get("format_version")
    if ver != FORMAT_VERSION:
        raise ValueError(
            f"{p} has dataset format_version {ver!r}; this distnav reads version {FORMAT_VERSION} "
            "(regenerate the store, or convert it)"
        )
    a = root.attrs
    check_spec(a.get("spec"), p, fields={dotted: a[key] for key, dotted in _SPEC_ATTRS.items() if key in a})
    return root


def layout_of(root: zarr.Group) -> StoreLayout:
    a = root.attrs
    return StoreLayout(int(a["num_shards"]), int(a["samples_per_shard"]), int(a["local_size_cells"]), float(a["cell_size_m"]))


def complete_shards(root: zarr.Group) -> np.ndarray:
    """Indices of the shards that are fully written."""
    return np.nonzero(root["complete"][:])[0]


def write_house_gt(root: zarr.Group, seed: int, distance_m: np.ndarray, origin_xy_m, cell_size_m: float) -> None:
    name = str(int(seed))
    arr = root["gt"].create_array(
        name, shape=distance_m.shape, chunks=distance_m.shape, dtype="float16", compressors=_ZSTD,
        fill_value=np.inf, overwrite=True,
    )
    arr[...] = distance_m.astype(np.float16)
    arr.attrs.update({"origin_xy_m": [float(v) for v in origin_xy_m], "cell_size_m": float(cell_size_m)})


def write_shard(root: zarr.Group, shard: int, samples: dict[str, np.ndarray]) -> None:
    """Write the arrays of one shard (each with samples_per_shard rows), then mark it complete."""
    s = int(root.attrs["samples_per_shard"])
    lo, hi = shard * s, (shard + 1) * s
    for name in ("maps", "window_rc", "agent_rc", "pose", "house", "episode", "step"):
        data = samples[name]
        if len(data) != s:
            raise ValueError(f"shard {shard}: {name} has {len(data)} rows, the store takes {s} per shard")
        root[name][lo:hi] = data
    root["complete"][shard] = True


def pack_map(local_map: np.ndarray) -> np.ndarray:
    return np.packbits(local_map.reshape(-1).astype(bool))


def unpack_maps(packed: np.ndarray, local_size_cells: int = SPEC.map.local_size_cells) -> np.ndarray:
    """(..., packed) uint8 -> (..., 17, n, n) bool."""
    n = local_size_cells
    bits = np.unpackbits(packed, axis=-1, count=NUM_MAP_CHANNELS * n * n)
    return bits.reshape(*packed.shape[:-1], NUM_MAP_CHANNELS, n, n).astype(bool)


def crop_gt(gt: np.ndarray, window_rc, size: int) -> np.ndarray:
    """(6, size, size) crop of a house GT at a window origin, +inf outside the house grid."""
    out = np.full((gt.shape[0], size, size), np.inf, dtype=np.float32)
    r0, c0 = int(window_rc[0]), int(window_rc[1])
    h, w = gt.shape[1:]
    rs, re = max(r0, 0), min(r0 + size, h)
    cs, ce = max(c0, 0), min(c0 + size, w)
    if rs < re and cs < ce:
        out[:, rs - r0 : re - r0, cs - c0 : ce - c0] = gt[:, rs:re, cs:ce]
    return out


class HouseGTCache:
    """Reads each house's GT once and crops sample windows from it."""

    def __init__(self, root: zarr.Group, max_houses: int = 64):
        self.root = root
        self.max_houses = max_houses
        self._cache: dict[int, np.ndarray] = {}

    def house(self, seed: int) -> np.ndarray:
        seed = int(seed)
        if seed not in self._cache:
            if len(self._cache) >= self.max_houses:
                self._cache.pop(next(iter(self._cache)))
            self._cache[seed] = self.root["gt"][str(seed)][...].astype(np.float32)
        return self._cache[seed]

    def local_gt(self, seed: int, window_rc) -> np.ndarray:
        return crop_gt(self.house(seed), window_rc, int(self.root.attrs["local_size_cells"]))


def check_config_matches(root: zarr.Group, config: dict) -> None:
    """On resume: the stored generation config must equal the requested one."""
    stored = root.attrs.get("config")
    if stored != json.loads(json.dumps(config)):
        diff = sorted(k for k in set(stored or {}) | set(config) if (stored or {}).get(k) != config.get(k))
        raise ValueError(
            f"{root.store} was made with another config (differs in {diff}); "
            "use a new --out, or the same settings to resume"
        )

"""The dataset format: a Zarr v3 store of (local semantic map, ground-truth distance) pairs.

Layout (format version 2):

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
    complete    (S,) bool        shard s is fully written (one uncompressed one-byte chunk
                                 per shard: workers never write the same object)
    gt/<seed>   (6, H, W) float16 continuous ground-truth distance (m, +inf unreachable)
                                 of one house on its lattice-aligned grid, one chunk;
                                 attributes: grid origin and cell size
    integrity/<s>                the manifest of complete shard s (group attributes): per
                                 array, the keys of the objects that hold the shard with
                                 their sizes and CRC-32s (datagen/dataset/integrity.py)

Every per-sample array is chunked by one sample and sharded by `samples_per_shard`
(Zarr's sharding codec, zstd inside), so shard s holds samples [s*S, (s+1)*S) and is written
by one worker in one go. A shard counts only once `complete[s]` is set, after its house's GT
and all its arrays are written, read back and recorded in its manifest: a killed run leaves
at worst a shard that is not complete, which the next run rewrites whole, and readers never
see it. Readers check a shard's objects against its manifest (presence and size) when they
open it, and its house's GT checksum when they load it; a missing, short or corrupt object,
or a decode error, is a `StoreIntegrityError` naming store, shard, house and array.
`complete_shards` counts only flagged shards that pass the size check, so a resumed run
regenerates the damaged ones. The GT of a house is written in place, never deleted, and a
GT that differs from the one an intact complete shard records is refused.

Format version 1 (no manifests, a zstd-compressed flag) is still read, with a warning: its
shards are checked for presence only (maps and GT objects). It is not resumed.

Continuous distances are kept, not bins, so every partition and the regression variant
train from the same data. `open_store` compares the recorded spec (or, in a store made
before the spec was recorded, its map and category attributes) with the running one
(datagen.spec.check_spec). `local_gt(store, i)` crops a sample's GT from its house grid
(+inf outside), so readers never handle the window themselves.
"""

from __future__ import annotations

import contextlib
import json
import logging
import warnings
from dataclasses import dataclass
from pathlib import Path

import numpy as np
import zarr
from zarr.codecs import ZstdCodec

from datagen.dataset.integrity import (
    HINT,
    MANIFEST_GROUP,
    SAMPLE_ARRAYS,
    ShardIndex,
    ShardManifest,
    StoreIntegrityError,
    StoreIntegrityWarning,
    check_store,
    named_read,
    record_shard,
    store_name,
    write_manifest,
)
from datagen.spec import SPEC, check_spec
from datagen.world.categories import MAP_CHANNELS, NUM_MAP_CHANNELS, TARGET_CATEGORIES
from datagen.world.window import crop_window

__all__ = ["SAMPLE_ARRAYS", "StoreIntegrityError", "StoreIntegrityWarning"]

FORMAT = "distnav-dataset"
FORMAT_VERSION = 2
READ_VERSIONS = (1, 2)  # version 1: no integrity manifests, read with a warning
_LOG = logging.getLogger(__name__)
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
    root.create_group("gt")
    root.create_group(MANIFEST_GROUP)
    # the flags last: a store whose `complete` array exists has every other node
    root.create_array("complete", shape=(layout.num_shards,), chunks=(1,), dtype="bool", fill_value=False, compressors=None)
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
    if ver not in READ_VERSIONS:
        raise ValueError(
            f"{p} has dataset format_version {ver!r}; this distnav reads versions {list(READ_VERSIONS)} "
            "(regenerate the store, or convert it)"
        )
    if ver != FORMAT_VERSION:
        if mode != "r":
            raise ValueError(
                f"{p} has dataset format_version {ver!r} (no integrity manifests); this distnav writes version "
                f"{FORMAT_VERSION} and does not resume or change it: regenerate it into a new --out"
            )
        warnings.warn(
            f"store {p} is dataset format version {ver} and has no integrity manifests: its shards are checked for "
            "presence only (maps and ground truth), not sizes or checksums; regenerate it for the full checks",
            StoreIntegrityWarning, stacklevel=2,
        )
    a = root.attrs
    check_spec(a.get("spec"), p, fields={dotted: a[key] for key, dotted in _SPEC_ATTRS.items() if key in a})
    return root


def layout_of(root: zarr.Group) -> StoreLayout:
    a = root.attrs
    return StoreLayout(int(a["num_shards"]), int(a["samples_per_shard"]), int(a["local_size_cells"]), float(a["cell_size_m"]))


def complete_shards(root: zarr.Group, *, checksums: bool = False) -> np.ndarray:
    """Indices of the shards that are flagged complete and whose objects are all there with
    their recorded sizes (and CRC-32s, with `checksums`: integrity.check_store); the damaged
    ones are logged, and count as not complete, so that a resumed run rewrites them."""
    check = check_store(root, checksums=checksums)
    if check.damaged:
        _LOG.warning("store %s: %d damaged shard(s) count as not complete:\n  %s", check.store, len(check.damaged),
                     "\n  ".join(check.lines()))
    return np.asarray(check.intact, dtype=np.int64)


def _stored_gt(gt: zarr.Group, name: str) -> tuple[zarr.Array | None, np.ndarray | None]:
    """The stored GT array of a house and its values (None where missing or unreadable)."""
    try:
        arr = gt[name]
    except Exception:  # no such array, or its metadata is unreadable
        return None, None
    try:
        return arr, arr[...]
    except Exception:  # a chunk that does not decode: rewritten in place
        return arr, None


def _gt_holders(root: zarr.Group, house: int) -> list[int]:
    """The flagged shards whose manifest records this house's ground truth exactly as it is
    stored now (the shards a rewrite of that ground truth would change)."""
    idx, out = ShardIndex(root), []
    for s in np.nonzero(idx.flags()[0])[0] if idx.version >= 2 else []:
        with contextlib.suppress(StoreIntegrityError):
            if idx.manifest(int(s)).house == int(house) and not idx.gt_problems(house, int(s)):
                out.append(int(s))
    return out


def write_house_gt(root: zarr.Group, seed: int, distance_m: np.ndarray, origin_xy_m, cell_size_m: float) -> None:
    """Write a house's GT, then read it back. An existing GT is never deleted: equal, it is
    left as it is; of the same shape and dtype, it is written in place; one that an intact
    complete shard records and that differs from `distance_m` is refused."""
    name = str(int(seed))
    data = np.asarray(distance_m).astype(np.float16)
    attrs = {"origin_xy_m": [float(v) for v in origin_xy_m], "cell_size_m": float(cell_size_m)}
    arr, stored = _stored_gt(root["gt"], name)
    if arr is not None and stored is not None and stored.shape == data.shape and np.array_equal(stored, data, equal_nan=True) \
            and dict(arr.attrs) == attrs:
        return  # already written (a second writer, or a resumed shard of this house)
    if arr is not None:
        holders = _gt_holders(root, int(seed))
        if holders:
            raise StoreIntegrityError(
                f"store {store_name(root)}: gt/{name} differs from the one complete shard(s) {holders} record "
                f"(stored shape {arr.shape}, new {data.shape}): it is not overwritten; the store was made with "
                "another procedure or config (use a new --out)", store_name(root))
    if arr is None or arr.shape != data.shape or arr.dtype != np.float16:
        # no GT yet, or an unreadable / other-shaped one that no complete shard holds
        try:
            arr = root["gt"].create_array(name, shape=data.shape, chunks=data.shape, dtype="float16", compressors=_ZSTD,
                                          fill_value=np.inf, overwrite=arr is not None)
        except zarr.errors.ContainsArrayError:  # created by another writer since
            arr = root["gt"][name]
    arr[...] = data
    if dict(arr.attrs) != attrs:
        arr.attrs.update(attrs)
    with named_read(ShardIndex(root), f"gt/{name}", None, int(seed)):
        back = root["gt"][name][...]
    if not np.array_equal(back, data, equal_nan=True):
        raise StoreIntegrityError(f"store {store_name(root)}: gt/{name} reads back other values than were written", store_name(root))


def seal_shard(root: zarr.Group, shard: int, samples: dict[str, np.ndarray], arrays: dict[str, zarr.Array] | None = None
               ) -> ShardManifest:
    """Record a written shard's manifest from its stored objects (an array that holds data
    other than its fill value must have one; `arrays`: the per-sample arrays, opened
    already), write it, then check the objects against the manifest read back (sizes and
    CRC-32s); the caller sets the flag after. (write_house_gt has read the GT back.)"""
    arrays = arrays or {name: root[name] for name in SAMPLE_ARRAYS}
    idx = ShardIndex(root)
    house = int(samples["house"][0])
    man = record_shard(root, shard, house, arrays)
    for name, recs in man.objects.items():
        data = samples.get(name)
        lost = np.any(np.asarray(data) != arrays[name].fill_value) if data is not None else name.startswith("gt/")
        if lost and all(r.bytes is None for r in recs):
            idx.fail(shard, name, f"was written but no object of it is stored ({', '.join(r.key for r in recs)})", house)
    write_manifest(root, man)
    if problems := idx.object_problems(man, man.records, checksums=True):
        idx.fail(shard, problems[0].array, f"changed while it was recorded: {problems[0].text}", house)
    return man


def _flagged(root: zarr.Group, shard: int) -> bool:
    try:
        return bool(root["complete"][shard])
    except Exception:  # a flag chunk that does not decode: rewritten below
        return False


def write_shard(root: zarr.Group, shard: int, samples: dict[str, np.ndarray]) -> None:
    """Write the arrays of one shard (each with samples_per_shard rows, one house, whose GT
    write_house_gt wrote), read them back, record the shard's manifest, then flag it
    complete. A shard flagged complete is left as it is if it is intact and holds these
    samples; otherwise (a damaged shard being regenerated) it is unflagged first."""
    s = int(root.attrs["samples_per_shard"])
    lo, hi = shard * s, (shard + 1) * s
    for name in SAMPLE_ARRAYS:
        if len(samples[name]) != s:
            raise ValueError(f"store {store_name(root)}: shard {shard}: {name} has {len(samples[name])} rows, the store takes {s} per shard")
    houses = np.unique(samples["house"])
    if len(houses) != 1:
        raise ValueError(f"store {store_name(root)}: shard {shard} holds houses {houses.tolist()}, a shard holds one")
    if str(int(houses[0])) not in root["gt"]:
        raise ValueError(f"store {store_name(root)}: shard {shard}: write the GT of house {int(houses[0])} (write_house_gt) first")
    arrays = {name: root[name] for name in SAMPLE_ARRAYS}
    if _flagged(root, shard):
        if not ShardIndex(root).shard_problems(shard, checksums=True) and all(
                np.array_equal(a[lo:hi], np.asarray(samples[n]).astype(a.dtype)) for n, a in arrays.items()):
            return
    root["complete"][shard] = False  # (a flag left by a damaged or undecodable shard: removed before the rewrite)
    for name, arr in arrays.items():
        arr[lo:hi] = samples[name]
    seal_shard(root, shard, samples, arrays)
    root["complete"][shard] = True


def read_shard_arrays(root: zarr.Group, index: ShardIndex, shard: int, names=("maps", "house", "window_rc"),
                      check: bool = True) -> dict[str, np.ndarray]:
    """The rows of one complete shard in the named arrays, each read named (a decode error is
    a StoreIntegrityError naming store, shard, house and array); with `check`, the shard's
    objects are first checked against its manifest (presence, sizes) and the `house` rows
    against the house it records."""
    s = int(root.attrs["samples_per_shard"])
    man = index.require_intact(shard) if check else None
    house = man.house if man is not None else None
    out = {}
    for name in names:
        with named_read(index, name, shard, house):
            out[name] = root[name][shard * s : (shard + 1) * s]
    if man is not None and "house" in out and (out["house"] != man.house).any():
        index.fail(shard, "house", f"holds houses {sorted(set(out['house'].tolist()))}, the manifest records house {man.house}", man.house)
    return out


def pack_map(local_map: np.ndarray) -> np.ndarray:
    return np.packbits(local_map.reshape(-1).astype(bool))


def unpack_maps(packed: np.ndarray, local_size_cells: int = SPEC.map.local_size_cells) -> np.ndarray:
    """(..., packed) uint8 -> (..., 17, n, n) bool."""
    n = local_size_cells
    bits = np.unpackbits(packed, axis=-1, count=NUM_MAP_CHANNELS * n * n)
    return bits.reshape(*packed.shape[:-1], NUM_MAP_CHANNELS, n, n).astype(bool)


def crop_gt(gt: np.ndarray, window_rc, size: int) -> np.ndarray:
    """(6, size, size) crop of a house GT at a window origin, +inf outside the house grid."""
    return crop_window(gt, window_rc, size, fill=np.inf, dtype=np.float32)


class HouseGTCache:
    """Reads each house's GT once and crops sample windows from it. A load checks the GT's
    objects first (size and CRC-32 against the manifest of `shard`, the shard being read;
    presence alone without one), so a missing chunk never reads as +inf; `check=False`
    (for the loader benchmark) skips that."""

    def __init__(self, root: zarr.Group, max_houses: int = 64, *, index: ShardIndex | None = None, check: bool = True):
        self.root = root
        self.max_houses = max_houses
        self.index = index or ShardIndex(root)
        self.check = check
        self._cache: dict[int, np.ndarray] = {}

    def house(self, seed: int, shard: int | None = None) -> np.ndarray:
        seed = int(seed)
        if seed not in self._cache:
            if self.check:
                problems = self.index.gt_problems(seed, shard)
                if problems:
                    raise StoreIntegrityError(f"store {self.index.name}: " + "; ".join(map(str, problems)) + f" ({HINT})",
                                              self.index.name, {p.shard: [p] for p in problems if p.shard is not None})
            with named_read(self.index, f"gt/{seed}", shard, seed):
                gt = self.root["gt"][str(seed)][...].astype(np.float32)
            if len(self._cache) >= self.max_houses:
                self._cache.pop(next(iter(self._cache)))
            self._cache[seed] = gt
        return self._cache[seed]

    def local_gt(self, seed: int, window_rc, shard: int | None = None) -> np.ndarray:
        return crop_gt(self.house(seed, shard), window_rc, int(self.root.attrs["local_size_cells"]))


def check_config_matches(root: zarr.Group, config: dict) -> None:
    """On resume: the stored generation config must equal the requested one."""
    stored = root.attrs.get("config")
    if stored != json.loads(json.dumps(config)):
        diff = sorted(k for k in set(stored or {}) | set(config) if (stored or {}).get(k) != config.get(k))
        raise ValueError(
            f"{root.store} was made with another config (differs in {diff}); "
            "use a new --out, or the same settings to resume"
        )

"""Store integrity: a manifest of the stored objects of every complete shard, and its checks.

A shard of a store (datagen/dataset/store.py) counts only once its `complete[s]` flag is
set. Before the writer sets it (store.write_shard: arrays, then the GT, already read back
and compared by write_house_gt), it reads the shard's stored objects back and records its
manifest in a Zarr group of its own, `integrity/<s>` (workers writing different shards
never write one object), reads that back and checks the objects against it. The manifest
lists, for each array of the shard, the store keys of the objects that hold it
(`maps/c/3/0`, `house/c/3`, ..., `gt/<seed>/c/0/0/0`, `gt/<seed>/zarr.json`), each with
its size in bytes and the CRC-32 of its stored bytes; `bytes: null` for an object Zarr did
not store because every value in it is the fill value (the `episode` of shard 0). The
manifest carries the CRC-32 of its own canonical JSON and holds no time, process or host:
two runs of one config write the same bytes.

The checks, from cheap to full:
    presence and size   a reader, whenever it opens a shard (one stat per object);
                        `check_store` also names a flag without a manifest, a manifest
                        without its flag, and a flag chunk that does not decode
    ground-truth CRC    when a reader loads a house's ground truth (once per house and cache)
    every checksum      `distnav inspect <store> --verify`, the data module's verify_checksums
Every failure is a `StoreIntegrityError` naming the store, the shard (its samples and
house) and the array; a Zarr error while reading a shard (`Zstd decompression error`, a
shard index checksum) is re-raised as one, with the same names. A corruption that keeps an
object's size is found when the shard is read if its bytes no longer decode, if it changes
the shard's house (checked against the manifest) or if it lies in the ground truth; else
(a map bit or a pose that still decodes) only the checksums find it.

Stores of format version 1 have no manifests: their shards are checked for presence only
(the maps object and the house's ground-truth objects).
"""

from __future__ import annotations

import asyncio
import contextlib
import json
import os
import zlib
from collections.abc import Iterator, Sequence
from dataclasses import dataclass, field
from itertools import product
from math import ceil
from pathlib import Path

import numpy as np
import zarr
from zarr.core.buffer import default_buffer_prototype
from zarr.core.buffer.cpu import Buffer
from zarr.core.sync import sync
from zarr.storage import LocalStore

SAMPLE_ARRAYS = ("maps", "window_rc", "agent_rc", "pose", "house", "episode", "step")
MANIFEST_GROUP = "integrity"
MANIFEST_FORMAT = "distnav-shard-manifest"
FLAG_TRUE = b"\x01"  # the stored bytes of a set complete flag (one uncompressed bool)
HINT = ("`distnav data` with the same --out and settings regenerates the damaged shards (it checks every checksum); "
        "`distnav inspect <store> --verify` lists them")


class StoreIntegrityError(ValueError):
    """A store object is missing, short, corrupt or undecodable; the message names the store,
    shard, house and array. `damaged` maps each damaged shard to its problems."""

    def __init__(self, message: str, store: str = "", damaged: dict[int, list[Problem]] | None = None):
        super().__init__(message)
        self.store, self.damaged = store, damaged or {}


class StoreIntegrityWarning(UserWarning):
    """A store whose integrity can be checked only in part (format version 1)."""


@dataclass(frozen=True)
class Problem:
    """One thing wrong with a shard (shard None: with the store as a whole)."""

    shard: int | None
    house: int | None
    samples: tuple[int, int] | None
    array: str
    text: str

    def __str__(self) -> str:
        house = f"house {self.house}" if self.house is not None else "house unknown"
        if self.shard is None:
            at = house if self.house is not None else "the store"
        else:
            at = f"shard {self.shard} (" + (f"samples {self.samples[0]}..{self.samples[1] - 1}, " if self.samples else "") + f"{house})"
        return f"{at}: array {self.array}: {self.text}"


def store_name(root: zarr.Group) -> str:
    return str(root.store.root) if isinstance(root.store, LocalStore) else str(root.store)


def crc32_hex(data: bytes) -> str:
    return f"{zlib.crc32(data):08x}"


def _canonical_crc(manifest: dict) -> str:
    return crc32_hex(json.dumps(manifest, sort_keys=True, separators=(",", ":")).encode())


@dataclass(frozen=True)
class ObjectRecord:
    key: str
    bytes: int | None  # None: not stored, every value is the fill value
    crc32: str | None


@dataclass(frozen=True)
class ShardManifest:
    shard: int
    house: int
    samples: tuple[int, int]
    objects: dict[str, tuple[ObjectRecord, ...]]  # array name -> the objects that hold the shard

    def to_json(self) -> dict:
        return {"format": MANIFEST_FORMAT, "version": 1, "shard": self.shard, "house": self.house,
                "samples": list(self.samples), "checksum": "crc32",
                "objects": {a: [vars(r) for r in recs] for a, recs in self.objects.items()}}

    @classmethod
    def from_json(cls, m: dict) -> ShardManifest:
        if m.get("format") != MANIFEST_FORMAT:
            raise ValueError(f"format {m.get('format')!r}, expected {MANIFEST_FORMAT!r}")
        objects = {a: tuple(ObjectRecord(str(r["key"]), r["bytes"], r["crc32"]) for r in recs) for a, recs in m["objects"].items()}
        return cls(int(m["shard"]), int(m["house"]), (int(m["samples"][0]), int(m["samples"][1])), objects)

    @property
    def records(self) -> list[tuple[str, ObjectRecord]]:
        return [(a, r) for a, recs in self.objects.items() for r in recs]


class Objects:
    """Sizes and bytes of a store's objects by key: file calls on a local store, Zarr's store
    API (sizes in one batch) on any other."""

    def __init__(self, store):
        self.store = store
        self.local = Path(store.root) if isinstance(store, LocalStore) else None

    def sizes(self, keys: Sequence[str]) -> list[int | None]:
        if self.local is not None:
            return [os.stat(self.local / k).st_size if os.path.isfile(self.local / k) else None for k in keys]

        async def one(k):
            with contextlib.suppress(FileNotFoundError):
                return await self.store.getsize(k)

        async def every():
            return await asyncio.gather(*(one(k) for k in keys))

        return list(sync(every()))

    def read(self, key: str) -> bytes | None:
        if self.local is not None:
            with contextlib.suppress(FileNotFoundError):
                return (self.local / key).read_bytes()
            return None
        buf = sync(self.store.get(key, prototype=default_buffer_prototype()))
        return None if buf is None else buf.to_bytes()

    def write(self, key: str, data: bytes) -> None:
        sync(self.store.set(key, Buffer.from_bytes(data)))  # atomic on a local store (a file renamed into place)

    def children(self, prefix: str) -> list[str]:
        if self.local is not None:
            return sorted(os.listdir(self.local / prefix)) if (self.local / prefix).is_dir() else []

        async def every():
            return [k async for k in self.store.list_dir(prefix)]

        return sorted(sync(every()))


def manifest_key(shard: int) -> str:
    return f"{MANIFEST_GROUP}/{int(shard)}/zarr.json"


def gt_keys(house: int) -> list[str]:
    """The objects of a house's ground truth: its one chunk and its metadata (origin, cell)."""
    return [f"gt/{int(house)}/c/0/0/0", f"gt/{int(house)}/zarr.json"]


def _shard_keys(arr: zarr.Array, shard: int) -> list[str]:
    """The keys of the objects (Zarr shards) that hold one sample shard of a per-sample array
    (Zarr v3's default chunk key encoding)."""
    grid = arr.metadata.chunk_grid.chunk_shape
    ranges = [range(shard, shard + 1), *(range(ceil(d / c)) for d, c in zip(arr.shape[1:], grid[1:]))]
    return [f"{arr.path}/c/" + "/".join(map(str, coords)) for coords in product(*ranges)]


def record_shard(root: zarr.Group, shard: int, house: int, arrays: dict[str, zarr.Array] | None = None) -> ShardManifest:
    """The manifest of a shard as it is stored now (every object read once); `arrays`: the
    per-sample arrays, opened already."""
    s = int(root.attrs["samples_per_shard"])
    keys = {}
    for name in SAMPLE_ARRAYS:
        arr = arrays[name] if arrays else root[name]
        if arr.metadata.chunk_grid.chunk_shape[0] != s:
            raise ValueError(f"store {store_name(root)}: array {name} is stored in runs of "
                             f"{arr.metadata.chunk_grid.chunk_shape[0]} samples, not the {s} of a shard")
        keys[name] = _shard_keys(arr, shard)
    keys[f"gt/{int(house)}"] = gt_keys(house)
    objs, objects = Objects(root.store), {}
    for name, ks in keys.items():
        data = [objs.read(k) for k in ks]
        objects[name] = tuple(ObjectRecord(k, None if d is None else len(d), None if d is None else crc32_hex(d)) for k, d in zip(ks, data))
    return ShardManifest(int(shard), int(house), (shard * s, (shard + 1) * s), objects)


def write_manifest(root: zarr.Group, manifest: ShardManifest) -> None:
    """Write `integrity/<s>` (a Zarr group document whose attributes are the manifest and its
    CRC-32), then read it back."""
    m = manifest.to_json()
    doc = {"attributes": {"manifest": m, "manifest_crc32": _canonical_crc(m)}, "zarr_format": 3, "node_type": "group"}
    data, objs, key = json.dumps(doc, indent=2).encode(), Objects(root.store), manifest_key(manifest.shard)
    objs.write(key, data)
    if objs.read(key) != data:
        raise StoreIntegrityError(f"store {store_name(root)}: the manifest {key} does not read back as written", store_name(root))


@contextlib.contextmanager
def named_read(index: ShardIndex, array: str, shard: int | None, house: int | None = None) -> Iterator[None]:
    """Re-raise any error of a Zarr read (decode, checksum, a missing metadata object) as a
    StoreIntegrityError naming the store, shard, house and array."""
    try:
        yield
    except StoreIntegrityError:
        raise
    except Exception as e:
        p = index.problem(shard, array, f"cannot be read: {type(e).__name__}: {e}", house)
        raise StoreIntegrityError(f"store {index.name}: {p} ({HINT})", index.name, {shard: [p]} if shard is not None else {}) from e


@dataclass
class StoreCheck:
    """What a check of a store found: the flagged shards, and the damaged ones (flagged shards
    that fail, flag chunks that do not decode, manifests without a flag)."""

    store: str
    checked: str  # "presence" (format version 1), "sizes" or "checksums"
    flagged: list[int]
    damaged: dict[int, list[Problem]] = field(default_factory=dict)
    houses: dict[int, int | None] = field(default_factory=dict)  # the house of each intact shard

    @property
    def intact(self) -> list[int]:
        return [s for s in self.flagged if s not in self.damaged]

    def lines(self) -> list[str]:
        return [str(p) for s in sorted(self.damaged) for p in self.damaged[s]]

    def error(self) -> StoreIntegrityError:
        n, body = len(self.damaged), "\n  ".join(self.lines())
        return StoreIntegrityError(f"store {self.store}: {n} damaged shard{'s' if n != 1 else ''} (checked: {self.checked}):"
                                   f"\n  {body}\n({HINT})", self.store, self.damaged)


def damage_error(checks: Sequence[StoreCheck]) -> StoreIntegrityError:
    """One error for the damaged shards of several stores (the first store's in its fields)."""
    errors = [c.error() for c in checks]
    return StoreIntegrityError("\n".join(map(str, errors)), errors[0].store, errors[0].damaged)


class ShardIndex:
    """A store's flags and manifests, read once and kept, and the checks of one shard."""

    def __init__(self, root: zarr.Group, name: str | None = None):
        self.root, self.name = root, name or store_name(root)
        self.version = int(root.attrs["format_version"])
        self.samples_per_shard, self.num_shards = int(root.attrs["samples_per_shard"]), int(root.attrs["num_shards"])
        self.objects = Objects(root.store)
        self._flags: tuple[np.ndarray, dict[int, str]] | None = None
        self._manifests: dict[int, ShardManifest] = {}

    def samples(self, shard: int) -> tuple[int, int]:
        return shard * self.samples_per_shard, (shard + 1) * self.samples_per_shard

    def house_of(self, shard: int) -> int | None:
        """The shard's house, from its manifest or else its first sample (None if unreadable)."""
        if self.version >= 2:
            with contextlib.suppress(StoreIntegrityError):
                return self.manifest(shard).house
        return self._first_house(shard)

    def _first_house(self, shard: int) -> int | None:
        try:
            return int(self.root["house"][shard * self.samples_per_shard])
        except Exception:
            return None

    def problem(self, shard: int | None, array: str, text: str, house: int | None = None) -> Problem:
        if house is None and shard is not None:
            house = self.house_of(shard)
        return Problem(shard, house, self.samples(shard) if shard is not None else None, array, text)

    def fail(self, shard: int, array: str, text: str, house: int | None = None):
        p = self.problem(shard, array, text, house)
        raise StoreIntegrityError(f"store {self.name}: {p} ({HINT})", self.name, {shard: [p]})

    def flags(self) -> tuple[np.ndarray, dict[int, str]]:
        """The complete flags, and the shards whose flag chunk does not decode (their error)."""
        if self._flags is None:
            if "complete" not in self.root:
                raise StoreIntegrityError(
                    f"store {self.name}: the array `complete` (the shards' flags) is missing, so no shard can be trusted; "
                    "`distnav data` will not delete a store that holds data: move this one away and regenerate it", self.name)
            with named_read(self, "complete", None):
                arr = self.root["complete"]
            flags, broken = np.zeros(self.num_shards, bool), {}
            try:
                flags[:] = arr[...]
            except Exception:  # find the chunks that do not decode
                for s in range(self.num_shards):
                    try:
                        flags[s] = bool(arr[s])
                    except Exception as e:
                        broken[s] = f"{type(e).__name__}: {e}"
            self._flags = (flags, broken)
        return self._flags

    def manifest(self, shard: int) -> ShardManifest | None:
        """A flagged shard's manifest (None in a format version 1 store); a missing or
        unreadable one is a StoreIntegrityError."""
        if self.version < 2:
            return None
        if shard not in self._manifests:
            key = manifest_key(shard)
            raw = self.objects.read(key)
            if raw is None:
                self.fail(shard, MANIFEST_GROUP, f"the manifest {key} is missing (the shard is flagged complete without one)",
                          self._first_house(shard))
            try:
                attrs = json.loads(raw)["attributes"]
                if _canonical_crc(attrs["manifest"]) != attrs["manifest_crc32"]:
                    raise ValueError("its content does not match its own CRC-32")
                man = ShardManifest.from_json(attrs["manifest"])
                if man.shard != shard:
                    raise ValueError(f"it describes shard {man.shard}")
            except (ValueError, KeyError, TypeError, IndexError) as e:
                self.fail(shard, MANIFEST_GROUP, f"the manifest {key} is unreadable or corrupt ({type(e).__name__}: {e})",
                          self._first_house(shard))
            self._manifests[shard] = man
        return self._manifests[shard]

    def object_problems(self, man: ShardManifest, records: list[tuple[str, ObjectRecord]], checksums: bool) -> list[Problem]:
        """The recorded objects that are missing, of another size, or (with checksums) of
        other bytes."""
        out = []
        for (array, r), size in zip(records, self.objects.sizes([r.key for _, r in records])):
            text = None
            if r.bytes is None and size is not None:
                text = f"object {r.key} exists ({size} bytes), the manifest records it as not stored (all fill values)"
            elif r.bytes is not None and size is None:
                text = f"object {r.key} is missing (the manifest records {r.bytes} bytes)"
            elif size != r.bytes:
                text = f"object {r.key} has {size} bytes, the manifest records {r.bytes} (short or overwritten)"
            elif checksums and r.bytes is not None and (crc := crc32_hex(self.objects.read(r.key) or b"")) != r.crc32:
                text = f"object {r.key}: CRC-32 {crc}, the manifest records {r.crc32} (same size, other bytes: corrupt)"
            if text:
                out.append(self.problem(man.shard, array, text, man.house))
        return out

    def shard_problems(self, shard: int, checksums: bool = False) -> list[Problem]:
        """What is wrong with a flagged shard: its manifest, the sizes (and CRCs, and the flag's
        byte) of its objects; in a version 1 store the presence of its maps and GT objects."""
        try:
            man = self.manifest(shard)
        except StoreIntegrityError as e:
            return e.damaged[shard]
        if man is None:  # format version 1: presence only
            key, house = f"maps/c/{shard}/0", self.house_of(shard)
            out = [self.problem(shard, "maps", f"object {key} is missing", house)] if self.objects.sizes([key])[0] is None else []
            if house is None:
                return [*out, self.problem(shard, "house", "the house of the shard's first sample cannot be read")]
            return out + self.gt_problems(house, None, shard)
        out = self.object_problems(man, man.records, checksums)
        flag = self.objects.read(f"complete/c/{shard}") if checksums else FLAG_TRUE
        if flag not in (None, FLAG_TRUE):
            out.append(self.problem(shard, "complete", f"flag chunk complete/c/{shard} holds {flag!r}, a set flag is {FLAG_TRUE!r}",
                                    man.house))
        return out

    def require_intact(self, shard: int) -> ShardManifest | None:
        """The manifest of a shard that is flagged complete and whose objects are all present
        with their recorded sizes; else a StoreIntegrityError naming what is wrong."""
        flags, broken = self.flags()
        if shard in broken:
            self.fail(shard, "complete", f"flag chunk complete/c/{shard} cannot be read: {broken[shard]}")
        if not flags[shard]:
            self.fail(shard, "complete", "the shard is not flagged complete")
        problems = self.shard_problems(shard)
        if problems:
            raise StoreIntegrityError(f"store {self.name}: " + "; ".join(map(str, problems)) + f" ({HINT})", self.name, {shard: problems})
        return self.manifest(shard)

    def gt_problems(self, house: int, shard: int | None, name_shard: int | None = None) -> list[Problem]:
        """Size and CRC of a house's ground-truth objects against its shard's manifest, or
        (version 1, or no shard known) their presence; problems name `name_shard` if given."""
        man = self.manifest(shard) if shard is not None else None
        array = f"gt/{int(house)}"
        if man is not None and array in man.objects:
            return self.object_problems(man, [(array, r) for r in man.objects[array]], checksums=True)
        at = shard if name_shard is None else name_shard
        sizes = self.objects.sizes(gt_keys(house))
        return [self.problem(at, array, f"object {k} is missing", house) for k, size in zip(gt_keys(house), sizes) if size is None]


def check_store(root: zarr.Group, checksums: bool = False, name: str | None = None) -> StoreCheck:
    """Check every flagged shard of a store (sizes, or every checksum), and find the
    manifests without a flag and the flag chunks that do not decode."""
    idx = ShardIndex(root, name)
    flags, broken = idx.flags()
    check = StoreCheck(idx.name, "presence" if idx.version < 2 else ("checksums" if checksums else "sizes"),
                       [int(s) for s in np.nonzero(flags)[0]])
    for s, err in broken.items():
        check.damaged[s] = [idx.problem(s, "complete", f"flag chunk complete/c/{s} cannot be read: {err}")]
    for s in check.flagged:
        if problems := idx.shard_problems(s, checksums):
            check.damaged[s] = problems
    for child in idx.objects.children(MANIFEST_GROUP) if idx.version >= 2 else []:
        s = int(child) if child.isdigit() else -1
        if 0 <= s < idx.num_shards and not flags[s] and s not in broken:
            check.damaged[s] = [idx.problem(s, "complete", f"the manifest {manifest_key(s)} exists but the flag is not set (its "
                                            "chunk was lost, or a generator was stopped, or is still writing, between the two)")]
    check.houses = {s: idx.house_of(s) for s in check.intact}
    return check

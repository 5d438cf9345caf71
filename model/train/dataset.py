"""Shard-aware reading of dataset stores for training (torch only, no Lightning).

Every Zarr read carries a fixed overhead, while a whole shard (one house,
`samples_per_shard` samples) comes in one read, far cheaper per sample. So the
dataset iterates over shards: each epoch the shards are shuffled (seeded by epoch), split
between distributed ranks and loader workers, read `shards_in_buffer` at a time and
shuffled inside that buffer.

A sample is a dict of:
    map       (17, H, W) uint8   the agent's local map (0/1)
    distance  (6, H, W) float16  continuous ground-truth distance, +inf kept
    mask      (H, W) bool        B_exp: cells within frontier_radius_m of the frontier
Labels (bins for any partition, or clipped metres) are made from `distance` in the step.
Optional augmentation: the same random 90-degree rotation and flip for map, label, mask.

Integrity (datagen/dataset/integrity.py): `list_shards` checks every complete shard against
its manifest (objects present with their sizes; every CRC-32 with `checksums`) and refuses a
store with a damaged shard, naming each, or with `skip_damaged` leaves them out and logs a
warning that lists them. `read_shard` checks the shard's objects again before reading it,
that its samples are of the manifest's house, and its house's GT checksum when it loads it;
a decode error is re-raised naming store, shard, house and array.
"""

from __future__ import annotations

import logging
from collections.abc import Sequence

import numpy as np
import torch
from torch.utils.data import IterableDataset, get_worker_info

from datagen.dataset.integrity import ShardIndex, check_store, damage_error
from datagen.dataset.store import HouseGTCache, layout_of, open_store, read_shard_arrays, unpack_maps
from datagen.explore.frontier import near_frontier_mask
from datagen.spec import SPEC

ShardKey = tuple[int, int]  # (store index, shard index)
_LOG = logging.getLogger(__name__)


def list_shards(stores: Sequence[str], *, skip_damaged: bool = False, checksums: bool = False
                ) -> tuple[list[ShardKey], dict[ShardKey, tuple[int, int]]]:
    """Complete shards of every store, and the house (store, key) of each shard. A damaged
    shard (integrity.check_store: sizes, or every checksum) is a StoreIntegrityError naming
    every damaged shard of every store, or with `skip_damaged` left out with a warning."""
    keys, house, checks = [], {}, []
    for si, path in enumerate(stores):
        root = open_store(path)
        check = check_store(root, checksums=checksums, name=str(path))
        for sh in check.intact:  # the house: the manifest's (format version 1: the first sample's)
            keys.append((si, int(sh)))
            house[(si, int(sh))] = (si, int(check.houses[sh]))
        if check.damaged:
            checks.append(check)
    if checks and not skip_damaged:
        raise damage_error(checks)
    for c in checks:
        _LOG.warning("store %s: skipping %d damaged shard(s) (skip_damaged_shards):\n  %s", c.store, len(c.damaged),
                     "\n  ".join(c.lines()))
    return keys, house


def split_by_house(keys: list[ShardKey], house: dict, val_fraction: float, seed: int) -> tuple[list[ShardKey], list[ShardKey]]:
    """Train and validation shards with no house in both.

    Each store's houses are drawn in turn from one seeded generator, store 0 first, so
    appending a store keeps the validation houses of the stores before it: a model trained
    on store 0 alone and continued on stores 0 + 1 has seen none of the validation houses
    of either (as long as the stores hold different houses: a house is (store, seed)), and
    its validation figures stay comparable. The share is rounded per store, so a store of
    one house holds none out, and small stores hold out somewhat more than the fraction.
    """
    rng = np.random.default_rng(seed)
    val_h: set = set()
    for store in sorted({h[0] for h in house.values()}):
        houses = sorted({h for h in house.values() if h[0] == store})
        n_val = int(round(val_fraction * len(houses)))
        if val_fraction > 0 and len(houses) > 1:
            n_val = max(1, min(n_val, len(houses) - 1))
        val_h |= {houses[i] for i in rng.permutation(len(houses))[:n_val]}
    return [k for k in keys if house[k] not in val_h], [k for k in keys if house[k] in val_h]


class ShardSamples(IterableDataset):
    def __init__(
        self, stores: Sequence[str], shards: Sequence[ShardKey], frontier_radius_m: float = SPEC.map.frontier_radius_m,
        shuffle: bool = True, augment: bool = False, seed: int = 0, shards_in_buffer: int = 2,
        equal_ranks: bool = True, check_integrity: bool = True,
    ):
        """`check_integrity=False` skips the manifest checks of read_shard (only to measure
        their cost: bench_train); decode errors are named either way."""
        super().__init__()
        self.stores = list(stores)
        self.shards = list(shards)
        self.frontier_radius_m = frontier_radius_m
        self.shuffle, self.augment, self.seed = shuffle, augment, seed
        self.shards_in_buffer = max(1, shards_in_buffer)
        self.equal_ranks = equal_ranks
        self.check_integrity = check_integrity
        self.epoch = 0  # advanced by each __iter__ (workers must be persistent)
        self._roots: dict[int, object] = {}
        self._gt: dict[int, HouseGTCache] = {}
        self._index: dict[int, ShardIndex] = {}
        layouts = [layout_of(open_store(p)) for p in self.stores]  # one open per store
        self.samples_per_shard = [lay.samples_per_shard for lay in layouts]
        self.cell_size_m = [lay.cell_size_m for lay in layouts]

    def _rank(self) -> tuple[int, int]:
        if torch.distributed.is_available() and torch.distributed.is_initialized():
            return torch.distributed.get_rank(), torch.distributed.get_world_size()
        return 0, 1

    def my_shards(self, epoch: int) -> list[ShardKey]:
        order = list(self.shards)
        if self.shuffle:
            perm = np.random.default_rng([self.seed, epoch]).permutation(len(order))
            order = [order[i] for i in perm]
        rank, world = self._rank()
        if self.equal_ranks and world > 1:  # every rank the same count, or DDP hangs
            order = order[: len(order) // world * world]
        order = order[rank::world]
        info = get_worker_info()
        if info is not None:
            order = order[info.id :: info.num_workers]
        return order

    def __len__(self) -> int:
        rank, world = self._rank()
        n = len(self.shards) // world if (self.equal_ranks and world > 1) else -(-len(self.shards) // world)
        return sum(self.samples_per_shard[s] for s, _ in self.shards[:n]) if self.shards else 0

    def _root(self, si: int):
        if si not in self._roots:
            self._roots[si] = root = open_store(self.stores[si])
            self._index[si] = ShardIndex(root, self.stores[si])
            self._gt[si] = HouseGTCache(root, max_houses=8, index=self._index[si], check=self.check_integrity)
        return self._roots[si]

    def read_shard(self, key: ShardKey) -> list[dict[str, np.ndarray]]:
        si, sh = key
        root = self._root(si)
        idx = self._index[si]
        arrays = read_shard_arrays(root, idx, sh, check=self.check_integrity)
        packed, houses, windows = arrays["maps"], arrays["house"], arrays["window_rc"]
        n = int(root.attrs["local_size_cells"])
        maps = unpack_maps(packed, n)
        out = []
        for m, h, w in zip(maps, houses, windows):
            dist = self._gt[si].local_gt(int(h), w, shard=sh)
            mask = near_frontier_mask(m[1], m[0], self.frontier_radius_m, self.cell_size_m[si])
            out.append({"map": m.astype(np.uint8), "distance": dist.astype(np.float16), "mask": mask})
        return out

    @staticmethod
    def _augment(sample: dict, rng: np.random.Generator) -> dict:
        k, flip = int(rng.integers(4)), bool(rng.integers(2))
        out = {}
        for name, arr in sample.items():
            a = np.rot90(arr, k, axes=(-2, -1))
            if flip:
                a = a[..., ::-1]
            out[name] = np.ascontiguousarray(a)
        return out

    def __iter__(self):
        epoch = self.epoch
        self.epoch += 1
        mine = self.my_shards(epoch)
        info = get_worker_info()
        rng = np.random.default_rng([self.seed, epoch, info.id if info else 0, self._rank()[0], 7])
        for i in range(0, len(mine), self.shards_in_buffer):
            buf = [s for key in mine[i : i + self.shards_in_buffer] for s in self.read_shard(key)]
            order = rng.permutation(len(buf)) if self.shuffle else range(len(buf))
            for j in order:
                sample = self._augment(buf[j], rng) if self.augment else buf[j]
                yield {k: torch.from_numpy(v) for k, v in sample.items()}

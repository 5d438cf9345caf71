"""LightningDataModule over one or more dataset stores (local paths or any URL Zarr opens).

`prepare_data` validates every store (format, version, at least one complete shard, and
the integrity of every complete shard: its objects present with the sizes its manifest
records) and sets no state; `setup` lists the complete shards in every process (the same
check, every CRC-32 too with `verify_checksums`) and splits them into train and
validation by house (seeded), so that no house is in both. A damaged shard stops both
with a StoreIntegrityError naming each damaged shard (store, shard, house, array) before
training starts; `skip_damaged_shards: true` leaves those shards out instead, with a
logged warning that lists them.
"""

from __future__ import annotations

import lightning as L
from torch.utils.data import DataLoader

from datagen.dataset.integrity import check_store, damage_error
from datagen.dataset.store import open_store
from datagen.spec import SPEC
from model.train.dataset import ShardSamples, list_shards, split_by_house


class DistanceDataModule(L.LightningDataModule):
    def __init__(
        self,
        stores: list[str] = ["data/datasets/default"],  # noqa: B006 (LightningCLI needs a literal default)
        batch_size: int = 8,
        num_workers: int = 2,
        val_fraction: float = 0.1,
        seed: int = 0,
        augment: bool = True,
        frontier_radius_m: float = SPEC.map.frontier_radius_m,
        shards_in_buffer: int = 2,
        pin_memory: bool = True,
        shuffle_seed: int | None = None,
        skip_damaged_shards: bool = False,
        verify_checksums: bool = False,
    ):
        super().__init__()
        if not stores:
            raise ValueError("DistanceDataModule needs at least one store")
        if batch_size < 1 or num_workers < 0 or not 0 <= val_fraction < 1:
            raise ValueError(f"bad data settings: batch_size={batch_size}, num_workers={num_workers}, val_fraction={val_fraction}")
        self.save_hyperparameters()
        self.train_set: ShardSamples | None = None
        self.val_set: ShardSamples | None = None

    def prepare_data(self) -> None:
        checks = []
        for path in self.hparams.stores:
            check = check_store(open_store(path), name=str(path))
            if not check.flagged:
                raise ValueError(f"store {path} has no complete shard (is `make data` still running?)")
            checks.append(check)
        damaged = [c for c in checks if c.damaged]
        if damaged and not self.hparams.skip_damaged_shards:
            raise damage_error(damaged)
        for c in damaged:
            if not c.intact:
                raise ValueError(f"store {c.store} has no intact complete shard left to train on (skip_damaged_shards): "
                                 f"{c.error()}")

    def setup(self, stage: str | None = None) -> None:
        hp = self.hparams
        keys, house = list_shards(hp.stores, skip_damaged=hp.skip_damaged_shards, checksums=hp.verify_checksums)
        train, val = split_by_house(keys, house, hp.val_fraction, hp.seed)
        if not train:
            raise ValueError(f"no training shards in {hp.stores} after holding out {hp.val_fraction:.0%} of the houses")
        common = dict(frontier_radius_m=hp.frontier_radius_m, shards_in_buffer=hp.shards_in_buffer)
        # shuffle_seed re-draws the order of the training shards without touching the split
        # (e.g. to continue a run that stopped mid-epoch on shards it has not seen yet)
        order_seed = hp.seed if hp.shuffle_seed is None else hp.shuffle_seed
        self.train_set = ShardSamples(hp.stores, train, shuffle=True, augment=hp.augment, seed=order_seed, **common)
        self.val_set = ShardSamples(hp.stores, val, shuffle=False, augment=False, seed=hp.seed, **common)

    def _loader(self, ds: ShardSamples) -> DataLoader:
        hp = self.hparams
        # spawned, not forked, workers: a forked child inherits Zarr's asyncio loop thread
        # state from the parent (which opened the stores in setup) and can read fill values
        return DataLoader(
            ds, batch_size=hp.batch_size, num_workers=hp.num_workers, pin_memory=hp.pin_memory,
            persistent_workers=hp.num_workers > 0, drop_last=False,
            multiprocessing_context="spawn" if hp.num_workers > 0 else None,
        )

    def train_dataloader(self) -> DataLoader:
        # The shard order of epoch e is seeded by (seed, e): a resumed run continues with the
        # order of the epoch it resumes in, not epoch 0's (the loader is made after the
        # checkpoint is restored; persistent workers then advance the counter themselves).
        # (trainer.current_epoch is only brought up to date after the loaders are made; the
        # restored count of processed epochs already is.)
        trainer = getattr(self, "trainer", None)
        self.train_set.epoch = int(trainer.fit_loop.epoch_progress.current.processed) if trainer is not None else 0
        return self._loader(self.train_set)

    def val_dataloader(self) -> DataLoader:
        return self._loader(self.val_set)

"""Fault injection into a store: delete, truncate and corrupt (same size, other bytes) each
kind of object of shard 1 (its maps shard, a small per-sample shard, its house's GT chunk,
its complete flag, its manifest) and of a per-sample array no reader reads (pose). Each
fault must give a StoreIntegrityError naming store, shard, house and array from the reader,
from `distnav inspect --verify` and from the data module (before training when the size
check sees it, else when the shard is read, or at setup with verify_checksums); and
skip_damaged_shards must leave the named shard out, saying so."""

from __future__ import annotations

import logging
import re
import shutil
from pathlib import Path

import pytest

from datagen.dataset.generate import DataGenConfig, run
from datagen.dataset.inspect_store import main as inspect_main
from datagen.dataset.inspect_store import verify_store
from datagen.dataset.integrity import StoreIntegrityError
from model.train.cli import DistanceCLI, main
from model.train.datamodule import DistanceDataModule
from model.train.dataset import ShardSamples
from model.train.module import DistanceModel

TINY = DataGenConfig(world="small", num_shards=3, episodes_per_shard=1, steps_per_episode=16, sample_every_steps=8, frontier_fraction=0.5)

# the object of shard 1 (house seed 1) of each kind, and the array an error names for it
OBJECTS = {
    "maps": ("maps/c/1/0", "maps"),
    "house": ("house/c/1", "house"),
    "gt": ("gt/1/c/0/0/0", "gt/1"),
    "flag": ("complete/c/1", "complete"),
    "manifest": ("integrity/1/zarr.json", "integrity"),
}


def delete(f: Path) -> None:
    f.unlink()


def truncate(f: Path) -> None:
    f.write_bytes(f.read_bytes()[: len(f.read_bytes()) // 2])


def corrupt(f: Path) -> None:
    """Same size, other bytes: the first byte flipped (a shard's first inner chunk starts
    there, so its zstd frame header; a set flag's one byte becomes 0; the manifest's JSON
    brace)."""
    b = bytearray(f.read_bytes())
    b[0] ^= 0x01 if len(b) == 1 else 0xFF
    f.write_bytes(bytes(b))


FAULTS = {"delete": delete, "truncate": truncate, "corrupt": corrupt}
# the faults a presence/size check cannot see: found when the shard is read (decode error,
# or the GT's CRC when it is loaded), by --verify, or by the data module's verify_checksums
SAME_SIZE = {("maps", "corrupt"), ("house", "corrupt"), ("gt", "corrupt")}


@pytest.fixture(scope="module")
def store(tmp_path_factory) -> Path:
    out = tmp_path_factory.mktemp("faults") / "tiny.zarr"
    run(out, TINY, workers=1, progress=False)
    return out


def faulty(store: Path, tmp_path: Path, key: str, fault) -> Path:
    bad = tmp_path / "bad.zarr"
    shutil.copytree(store, bad)
    fault(bad / key)
    return bad


def named(bad: Path, array: str) -> str:
    return rf"(?s)store {re.escape(str(bad))}: .*shard 1 \(samples 2..3, house 1\): array {re.escape(array)}"


def data_module(bad: Path, **kw) -> DistanceDataModule:
    return DistanceDataModule(stores=[str(bad)], num_workers=0, batch_size=2, val_fraction=0.0, augment=False,
                              pin_memory=False, **kw)


@pytest.mark.parametrize("fault", list(FAULTS))
@pytest.mark.parametrize("kind", list(OBJECTS))
def test_each_fault_gives_a_named_error_from_reader_verify_and_data_module(store, tmp_path, kind, fault):
    key, array = OBJECTS[kind]
    bad = faulty(store, tmp_path, key, FAULTS[fault])
    pattern = named(bad, array)
    # the reader, asked for shard 1 (its neighbours still read)
    ds = ShardSamples([str(bad)], [(0, 0), (0, 1), (0, 2)], shuffle=False)
    assert len(ds.read_shard((0, 0))) == len(ds.read_shard((0, 2))) == 2
    with pytest.raises(StoreIntegrityError, match=pattern):
        ds.read_shard((0, 1))
    # inspect --verify: every checksum, a report per shard, then the error
    with pytest.raises(StoreIntegrityError, match=pattern):
        verify_store(bad)
    with pytest.raises(SystemExit, match=pattern):
        inspect_main([str(bad), "--verify", "--max-samples", "2"])
    # plain inspect (sizes; then its histograms read every sample through the checked reader)
    with pytest.raises(SystemExit, match=pattern):
        inspect_main([str(bad), "--max-samples", "50"])
    # the data module
    dm = data_module(bad)
    if (kind, fault) in SAME_SIZE:
        dm.prepare_data()
        dm.setup("fit")
        with pytest.raises(StoreIntegrityError, match=pattern):
            list(dm.train_dataloader())
        with pytest.raises(StoreIntegrityError, match=pattern):
            data_module(bad, verify_checksums=True).setup("fit")
    else:  # refused before training starts
        with pytest.raises(StoreIntegrityError, match=pattern):
            dm.prepare_data()
        with pytest.raises(StoreIntegrityError, match=pattern):
            dm.setup("fit")


def test_a_manifest_edited_into_other_valid_json_is_named(store, tmp_path):
    """A manifest whose recorded size has one digit changed (same length, still JSON) fails
    its own CRC-32, so neither it nor the shard it describes is trusted."""
    def edit(f: Path) -> None:
        text = f.read_text()
        i = text.index('"bytes": ') + len('"bytes": ')
        f.write_text(text[:i] + str((int(text[i]) + 1) % 10) + text[i + 1 :])

    bad = faulty(store, tmp_path, "integrity/1/zarr.json", edit)
    pattern = named(bad, "integrity") + r": the manifest integrity/1/zarr.json is unreadable or corrupt \(ValueError: its content does not match its own CRC-32\)"
    with pytest.raises(StoreIntegrityError, match=pattern):
        ShardSamples([str(bad)], [(0, 1)], shuffle=False).read_shard((0, 1))
    with pytest.raises(StoreIntegrityError, match=pattern):
        data_module(bad).prepare_data()


def test_a_house_object_swapped_for_another_shards_is_named_when_read(store, tmp_path):
    """Shard 2's house object in place of shard 1's (same size, decodes): the reader would pair
    shard 1's maps with house 2's GT; its check against the manifest's house names it."""
    def swap(f: Path) -> None:
        f.write_bytes((f.parents[0] / "2").read_bytes())

    assert (store / "house/c/1").stat().st_size == (store / "house/c/2").stat().st_size
    bad = faulty(store, tmp_path, "house/c/1", swap)
    with pytest.raises(StoreIntegrityError, match=named(bad, "house") + r": holds houses \[2\], the manifest records house 1"):
        ShardSamples([str(bad)], [(0, 1)], shuffle=False).read_shard((0, 1))
    with pytest.raises(StoreIntegrityError, match=named(bad, "house") + r": object house/c/1: CRC-32"):
        verify_store(bad)
    with pytest.raises(SystemExit, match=named(bad, "house") + r": holds houses \[2\], the manifest records house 1"):
        inspect_main([str(bad), "--max-samples", "50"])


def test_a_store_without_its_complete_array_is_named_with_what_to_do(store, tmp_path):
    bad = tmp_path / "bad.zarr"
    shutil.copytree(store, bad)
    shutil.rmtree(bad / "complete")
    pattern = rf"store {re.escape(str(bad))}: the array `complete` .* is missing.*move this one away and regenerate it"
    with pytest.raises(SystemExit, match=pattern):
        inspect_main([str(bad)])
    with pytest.raises(StoreIntegrityError, match=pattern):
        data_module(bad).prepare_data()


def test_a_corrupt_object_no_reader_reads_is_found_by_verify(store, tmp_path):
    """pose is not read for training: its corruption is found by --verify and verify_checksums."""
    bad = faulty(store, tmp_path, "pose/c/1/0", corrupt)
    pattern = named(bad, "pose") + r": object pose/c/1/0: CRC-32 [0-9a-f]{8}, the manifest records [0-9a-f]{8}"
    assert len(ShardSamples([str(bad)], [(0, 1)], shuffle=False).read_shard((0, 1))) == 2  # the training data is intact
    with pytest.raises(StoreIntegrityError, match=pattern):
        verify_store(bad)
    with pytest.raises(StoreIntegrityError, match=pattern):
        data_module(bad, verify_checksums=True).setup("fit")


def test_a_flag_byte_that_still_reads_as_set_is_named_by_verify(store, tmp_path):
    def other_true(f: Path) -> None:
        f.write_bytes(b"\xfe")

    bad = faulty(store, tmp_path, "complete/c/1", other_true)
    assert len(ShardSamples([str(bad)], [(0, 1)], shuffle=False).read_shard((0, 1))) == 2  # intact: the flag reads as set
    with pytest.raises(StoreIntegrityError, match=named(bad, "complete") + r": flag chunk complete/c/1 holds b'\\xfe'"):
        verify_store(bad)


def test_skip_damaged_shards_leaves_the_named_shards_out_and_says_so(store, tmp_path, caplog):
    bad = faulty(store, tmp_path, "maps/c/1/0", delete)
    dm = data_module(bad, skip_damaged_shards=True)
    dm.prepare_data()
    with caplog.at_level(logging.WARNING, logger="model.train.dataset"):
        dm.setup("fit")
    assert re.search(rf"store {re.escape(str(bad))}: skipping 1 damaged shard\(s\) \(skip_damaged_shards\):\n"
                     r"  shard 1 \(samples 2..3, house 1\): array maps: object maps/c/1/0 is missing", caplog.text)
    assert dm.train_set.shards == [(0, 0), (0, 2)]
    assert sum(len(b["map"]) for b in dm.train_dataloader()) == 4
    # every shard damaged: nothing left to train on
    for s in (0, 2):
        (bad / f"maps/c/{s}/0").unlink()
    with pytest.raises(ValueError, match=rf"store {re.escape(str(bad))} has no intact complete shard left"):
        data_module(bad, skip_damaged_shards=True).prepare_data()


def test_training_on_a_damaged_store_stops_before_the_first_step_and_the_yaml_can_skip(store, tmp_path):
    bad = faulty(store, tmp_path, "gt/1/c/0/0/0", delete)
    args = ["--model.width=4", f"--data.stores=[{bad}]", "--data.num_workers=0", "--data.batch_size=1",
            "--data.val_fraction=0.0", "--data.pin_memory=false", f"--trainer.default_root_dir={tmp_path}",
            "--trainer.max_steps=1", "--trainer.logger=false", "--trainer.enable_checkpointing=false",
            "--trainer.enable_progress_bar=false", "--trainer.enable_model_summary=false"]
    with pytest.raises(StoreIntegrityError, match=named(bad, "gt/1") + r": object gt/1/c/0/0/0 is missing"):
        main(args=["fit", *args])
    config = tmp_path / "skip.yaml"
    config.write_text("data:\n  skip_damaged_shards: true\n")
    cli = DistanceCLI(DistanceModel, DistanceDataModule, run=False, args=[*args, "--config", str(config)])
    assert cli.datamodule.hparams.skip_damaged_shards is True
    cli.datamodule.setup("fit")
    assert cli.datamodule.train_set.shards == [(0, 0), (0, 2)]

"""Store integrity (datagen/dataset/integrity.py): the shard manifests against the files on
disk, the presence/size and checksum checks on an intact store, the same bytes from two
runs, writers interleaved on one shard, a resumed run repairing a damaged shard, and the
stores of format version 1 (no manifests)."""

from __future__ import annotations

import itertools
import json
import logging
import shutil
import zlib
from pathlib import Path

import numpy as np
import pytest
import zarr

from datagen.dataset.generate import DataGenConfig, generate_shard, run
from datagen.dataset.inspect_store import describe, verify_store
from datagen.dataset.integrity import SAMPLE_ARRAYS, StoreIntegrityError, StoreIntegrityWarning, check_store
from datagen.dataset.store import (
    HouseGTCache,
    StoreLayout,
    complete_shards,
    create_store,
    open_store,
    write_house_gt,
    write_shard,
)
from model.train.dataset import ShardSamples, list_shards

TINY = DataGenConfig(world="small", num_shards=3, episodes_per_shard=1, steps_per_episode=16, sample_every_steps=8, frontier_fraction=0.5)
S = TINY.samples_per_shard


def tree(path: Path) -> dict[str, bytes]:
    return {str(p.relative_to(path)): p.read_bytes() for p in sorted(path.rglob("*")) if p.is_file()}


def manifest(store: Path, shard: int) -> dict:
    return json.loads((store / "integrity" / str(shard) / "zarr.json").read_text())["attributes"]


@pytest.fixture(scope="module")
def store(tmp_path_factory) -> Path:
    out = tmp_path_factory.mktemp("integrity") / "tiny.zarr"
    run(out, TINY, workers=1, progress=False)
    return out


@pytest.fixture(scope="module")
def shard1():
    return generate_shard(TINY, 1)


@pytest.fixture
def copy(store, tmp_path) -> Path:
    out = tmp_path / "copy.zarr"
    shutil.copytree(store, out)
    return out


def test_each_manifest_records_its_shards_objects_as_they_are_on_disk(store):
    root = open_store(store)
    recorded = set()
    for s in range(TINY.num_shards):
        attrs = manifest(store, s)
        m = attrs["manifest"]
        assert attrs["manifest_crc32"] == f"{zlib.crc32(json.dumps(m, sort_keys=True, separators=(',', ':')).encode()):08x}"
        assert (m["shard"], m["house"], m["samples"]) == (s, s, [s * S, (s + 1) * S])  # train house i has seed i
        assert list(m["objects"]) == [*SAMPLE_ARRAYS, f"gt/{s}"]
        for array, recs in m["objects"].items():
            for r in recs:
                f = store / r["key"]
                recorded.add(r["key"])
                if r["bytes"] is None:  # not stored: every value is the fill value 0
                    assert not f.exists() and not root[array][s * S : (s + 1) * S].any()
                else:
                    data = f.read_bytes()
                    assert r["bytes"] == len(data) and r["crc32"] == f"{zlib.crc32(data):08x}"
        assert [r["key"] for r in m["objects"]["maps"]] == [f"maps/c/{s}/0"]
        assert [r["key"] for r in m["objects"][f"gt/{s}"]] == [f"gt/{s}/c/0/0/0", f"gt/{s}/zarr.json"]
    # shard 0 of house seed 0: its house and episode objects are all zeros, so Zarr stores none
    assert {r["key"] for a in ("house", "episode") for r in manifest(store, 0)["manifest"]["objects"][a]} == {"house/c/0", "episode/c/0"}
    # every chunk of the store, and every house's metadata, is in exactly one manifest
    data_files = {k for k in tree(store) if "/c/" in k and not k.startswith("complete/")} | {f"gt/{s}/zarr.json" for s in range(3)}
    assert data_files == {k for k in recorded if (store / k).exists()}
    # a set flag is one uncompressed byte
    assert [(store / f"complete/c/{s}").read_bytes() for s in range(3)] == [b"\x01"] * 3


def test_an_intact_store_passes_the_size_and_checksum_checks(store):
    for checksums in (False, True):
        check = check_store(open_store(store), checksums=checksums)
        assert check.intact == [0, 1, 2] and check.damaged == {}
        assert check.checked == ("checksums" if checksums else "sizes")
    info = verify_store(store)
    assert info["shards_complete"] == "3 / 3" and info["shards_damaged"] == {} and info["verify"] == {"0": "ok", "1": "ok", "2": "ok"}
    assert complete_shards(open_store(store)).tolist() == [0, 1, 2]


def test_two_runs_of_one_config_write_the_same_bytes_manifests_included(store, tmp_path):
    """(tests/test_datagen.py compares the arrays of a 1- and a 2-worker run.)"""
    out = tmp_path / "again.zarr"
    run(out, TINY, workers=1, progress=False)
    a, b = tree(store), tree(out)
    assert a.keys() == b.keys() and any(k.startswith("integrity/1/") for k in a)
    assert [k for k in a if a[k] != b[k]] == []


def _empty(path: Path) -> zarr.Group:
    return create_store(path, StoreLayout(TINY.num_shards, S), {"config": {}})


STEPS = [("A", "gt"), ("A", "shard"), ("B", "gt"), ("B", "shard")]
# every order of two writers' steps on one shard that keeps each writer's own order
INTERLEAVINGS = [p for p in itertools.permutations(STEPS) if p.index(("A", "gt")) < p.index(("A", "shard"))
                 and p.index(("B", "gt")) < p.index(("B", "shard"))]


@pytest.mark.parametrize("order", INTERLEAVINGS, ids=lambda o: "-".join(w + s for w, s in o))
def test_two_writers_interleaved_on_one_shard_leave_it_complete_with_its_gt(order, shard1, tmp_path):
    res = shard1
    path = tmp_path / "s.zarr"
    _empty(path)
    roots = {"A": open_store(path, mode="r+"), "B": open_store(path, mode="r+")}
    seen = {}
    for writer, step in order:
        if step == "gt":
            write_house_gt(roots[writer], res.house_seed, res.gt, res.gt_origin_xy_m, res.cell_size_m)
        else:
            write_shard(roots[writer], 1, res.samples)
            # once complete, the shard's GT is never rewritten (the same file, untouched)
            seen.setdefault("gt", (path / "gt/1/c/0/0/0").stat())
    st = (path / "gt/1/c/0/0/0").stat()
    assert (st.st_ino, st.st_mtime_ns) == (seen["gt"].st_ino, seen["gt"].st_mtime_ns)
    root = open_store(path)
    assert root["complete"][...].tolist() == [False, True, False]
    assert check_store(root, checksums=True).damaged == {}
    np.testing.assert_array_equal(root["gt"]["1"][...], res.gt.astype(np.float16))
    for name in SAMPLE_ARRAYS:
        np.testing.assert_array_equal(root[name][S : 2 * S], res.samples[name])


def test_a_gt_that_differs_from_a_complete_shards_is_refused_and_kept(copy, shard1):
    before = tree(copy)
    res = shard1
    root = open_store(copy, mode="r+")
    with pytest.raises(StoreIntegrityError, match=rf"store {copy}: gt/1 differs from the one complete shard\(s\) \[1\] record"):
        write_house_gt(root, 1, res.gt + 1.0, res.gt_origin_xy_m, res.cell_size_m)
    assert tree(copy) == before
    # a GT that no complete shard holds (its shard unflagged) is rewritten in place
    root["complete"][1] = False
    write_house_gt(root, 1, res.gt + 1.0, res.gt_origin_xy_m, res.cell_size_m)
    np.testing.assert_array_equal(root["gt"]["1"][...], (res.gt + 1.0).astype(np.float16))


def test_a_gt_array_created_but_not_written_is_filled_in_place(shard1, tmp_path):
    """A writer that died after creating the GT array, before its data: the next write fills it."""
    res = shard1
    path = tmp_path / "s.zarr"
    root = _empty(path)
    root["gt"].create_array("1", shape=res.gt.shape, chunks=res.gt.shape, dtype="float16", fill_value=np.inf)
    write_house_gt(root, 1, res.gt, res.gt_origin_xy_m, res.cell_size_m)
    write_shard(root, 1, res.samples)
    assert check_store(open_store(path), checksums=True).intact == [1]
    np.testing.assert_array_equal(HouseGTCache(open_store(path)).house(1, shard=1), res.gt.astype(np.float16).astype(np.float32))


def test_write_shard_needs_its_house_gt_first_and_one_house(shard1, tmp_path):
    res = shard1
    root = _empty(tmp_path / "s.zarr")
    with pytest.raises(ValueError, match=r"shard 1: write the GT of house 1 \(write_house_gt\) first"):
        write_shard(root, 1, res.samples)
    mixed = {**res.samples, "house": np.array([1, 2])}
    with pytest.raises(ValueError, match=r"shard 1 holds houses \[1, 2\], a shard holds one"):
        write_shard(root, 1, mixed)
    assert not root["complete"][...].any()


def test_a_resumed_run_regenerates_the_damaged_shards(store, copy, caplog):
    (copy / "maps/c/1/0").unlink()
    (copy / "complete/c/2").unlink()  # a writer stopped between its manifest and its flag
    with caplog.at_level(logging.WARNING, logger="datagen.dataset.store"):
        assert complete_shards(open_store(copy)).tolist() == [0]
    assert "shard 1 (samples 2..3, house 1): array maps: object maps/c/1/0 is missing" in caplog.text
    assert "shard 2 (samples 4..5, house 2): array complete: the manifest integrity/2/zarr.json exists but the flag is not set" in caplog.text
    summary = run(copy, TINY, workers=1, progress=False)
    assert summary["shards_this_run"] == 2 and summary["complete_shards"] == 3
    assert tree(copy) == tree(store)


def _as_version_1(path: Path) -> None:
    """The layout of format version 1: no manifests (the format_version attribute says 1)."""
    shutil.rmtree(path / "integrity")
    meta = json.loads((path / "zarr.json").read_text())
    meta["attributes"]["format_version"] = 1
    (path / "zarr.json").write_text(json.dumps(meta))


def test_a_version_1_store_is_read_with_a_warning_and_checked_for_presence(store, copy):
    _as_version_1(copy)
    with pytest.warns(StoreIntegrityWarning, match=rf"store {copy} is dataset format version 1 .*presence only"):
        root = open_store(copy)
    check = check_store(root)
    assert check.checked == "presence" and check.intact == [0, 1, 2]
    with pytest.warns(StoreIntegrityWarning):
        keys, _ = list_shards([str(copy)])
        old = [s["distance"].numpy().tobytes() for s in ShardSamples([str(copy)], keys, shuffle=False)]
    new = [s["distance"].numpy().tobytes() for s in ShardSamples([str(store)], keys, shuffle=False)]
    assert old == new
    with pytest.raises(ValueError, match=r"format_version 1 \(no integrity manifests\).*does not resume"):
        open_store(copy, mode="r+")
    (copy / "maps/c/1/0").unlink()
    (copy / "gt/2/c/0/0/0").unlink()
    with pytest.warns(StoreIntegrityWarning):
        damaged = check_store(open_store(copy)).damaged
    assert [str(p) for p in damaged[1]] == ["shard 1 (samples 2..3, house 1): array maps: object maps/c/1/0 is missing"]
    assert [str(p) for p in damaged[2]] == ["shard 2 (samples 4..5, house 2): array gt/2: object gt/2/c/0/0/0 is missing"]
    with pytest.warns(StoreIntegrityWarning), pytest.raises(StoreIntegrityError, match=r"array gt/2: object gt/2/c/0/0/0 is missing"):
        HouseGTCache(open_store(copy)).house(2)


def test_describe_counts_only_intact_shards(copy):
    (copy / "house/c/2").unlink()
    size = manifest(copy, 2)["manifest"]["objects"]["house"][0]["bytes"]
    info = describe(copy)
    assert info["shards_complete"] == "2 / 3" and info["samples"] == 2 * S and info["integrity_checked"] == "sizes"
    assert info["shards_damaged"] == {"2": [f"shard 2 (samples 4..5, house 2): array house: object house/c/2 is missing "
                                            f"(the manifest records {size} bytes)"]}


def test_the_checks_work_on_a_store_that_is_not_a_local_folder(store):
    """Through Zarr's store API (here an in-memory store), as for a store opened by URL."""
    from zarr.core.buffer.cpu import Buffer

    objects = {k: Buffer.from_bytes(v) for k, v in tree(store).items()}
    root = zarr.open_group(store=zarr.storage.MemoryStore(objects), mode="r")
    check = check_store(root, checksums=True)
    assert check.intact == [0, 1, 2] and check.houses == {0: 0, 1: 1, 2: 2}
    del objects["maps/c/1/0"]
    objects["pose/c/2/0"] = Buffer.from_bytes(bytes(b ^ 0xFF for b in objects["pose/c/2/0"].to_bytes()))
    damaged = check_store(root, checksums=True).damaged
    assert sorted(damaged) == [1, 2]
    assert "array maps: object maps/c/1/0 is missing" in str(damaged[1][0])
    assert "array pose: object pose/c/2/0: CRC-32" in str(damaged[2][0])

"""A directory of scans as a world: discovery across formats, one shard per floor, and
`distnav eval --scenes-dir` with records that name the scan and floor."""

from __future__ import annotations

import dataclasses
import json
from pathlib import Path

import pytest
from test_datagen import TINY, _write_scan_room  # tests/ is on sys.path under pytest

from datagen.dataset.generate import DataGenConfig
from datagen.world.scan_checks import ScanImportError
from datagen.world.scan_dir import check_floor, find_scans, load_scan_floor, scan_floors, scan_map_cells
from datagen.world.scans import ScanFormatError, default_sidecar_path, scan_format
from datagen.world.topdown import compute_topdown
from datagen.world.worlds import DEFAULT_WORLD
from navigator.eval.episodes import SuiteConfig, make_episodes
from navigator.eval.evaluate import main as eval_main
from navigator.eval.records import read_records


@pytest.fixture(scope="module")
def scans(tmp_path_factory) -> Path:
    root = tmp_path_factory.mktemp("scans")
    (root / "b").mkdir()
    _write_scan_room(root, "room_a")
    _write_scan_room(root / "b", "room_b")  # scans may sit in sub-folders
    (root / "notes.txt").write_text("not a scan")
    (root / "loose.glb").write_bytes((root / "room_a.glb").read_bytes())  # a mesh without labels: skipped
    return root


def test_find_scans_and_floors(scans):
    assert [p.relative_to(scans).as_posix() for p in find_scans(scans)] == ["b/room_b.glb", "room_a.glb"]
    floors = scan_floors(str(scans))
    assert [(Path(p).name, k) for p, k in floors] == [("room_b.glb", 0), ("room_a.glb", 0)]
    with pytest.raises(ValueError, match="floor 1 does not exist"):
        load_scan_floor(floors[0][0], 1)


def test_scan_format_names_and_sidecar_rule(tmp_path):
    assert default_sidecar_path("x/scene0_vh_clean_2.labels.ply").name == "scene0_vh_clean_2.labels.json"
    assert default_sidecar_path("x/room.obj").name == "room.labels.json"
    assert scan_format(tmp_path / "s_vh_clean_2.labels.ply") == "scannet"
    assert scan_format(tmp_path / "a.semantic.glb") == "hm3d"
    assert scan_format(tmp_path / "a.house") == "matterport"
    (tmp_path / "habitat").mkdir()
    (tmp_path / "habitat" / "mesh_semantic.ply").write_bytes(b"")
    assert scan_format(tmp_path) == "replica"
    with pytest.raises(ScanFormatError, match=r"bare\.ply: not a scan .*\.house.*bare\.labels\.json beside it \(not found\)"):
        scan_format(tmp_path / "bare.ply")


def test_floor_check_counts_area_and_findable_targets(scans):
    scene = load_scan_floor(*scan_floors(str(scans))[1])
    td = compute_topdown(scene)
    check = check_floor(scene, td)
    assert check.usable and set(check.reachable) == {"chair", "bed"}
    assert check.findable == {"chair": 1, "couch": 0, "potted plant": 0, "bed": 1, "toilet": 0, "tv": 0}
    assert 3.0 < check.traversable_m2 < 12.0 and check.warnings == ()
    assert scan_map_cells(td) == 480  # a 4 m room: the paper's 24 m map holds it from anywhere
    # without targets, the floor says so; strict makes it an error
    bare = dataclasses.replace(scene, objects=[dataclasses.replace(o, category=None) for o in scene.objects])
    empty = check_floor(bare, td)
    assert not empty.usable and "no target category has a findable instance" in empty.warnings[0]
    with pytest.raises(ScanImportError, match="strict"):
        check_floor(bare, td, strict=True)


def test_data_shards_follow_the_floors(scans):
    cfg = DataGenConfig(scenes_dir=str(scans))
    assert cfg.num_shards == 2
    assert DataGenConfig(scenes_dir=str(scans), first_house=1).num_shards == 1
    with pytest.raises(ValueError, match=r"houses 0\.\.2 exceed the 2 scan floors in .*\(num_shards 3\)"):
        dataclasses.replace(TINY, world=DEFAULT_WORLD, scenes_dir=str(scans), num_shards=3)
    assert DataGenConfig().num_shards == 600


def test_scan_suite_episodes_name_their_floor(scans):
    suite = SuiteConfig(scenes_dir=str(scans), episodes_per_house=2)
    assert suite.num_houses == 2
    episodes = make_episodes(suite)
    assert len(episodes) == 4 and {e.house_seed for e in episodes} == {0, 1}
    assert all(e.scene.endswith(".glb#0") for e in episodes)
    assert [e.episode_id for e in episodes] == [0, 1, 100, 101]
    with pytest.raises(ValueError, match=r"floors 0\.\.2 .* exceed the 2 scan floors"):
        SuiteConfig(scenes_dir=str(scans), num_houses=3)
    with pytest.raises(ValueError, match="leave it at 'mp3d'"):
        SuiteConfig(scenes_dir=str(scans), world="small")


def test_eval_on_a_scan_directory(scans, tmp_path, capsys):
    out = tmp_path / "eval"
    eval_main(["--scenes-dir", str(scans), "--methods", "RandomExp", "Oracle", "--semantics", "gt_map",
               "--episodes-per-house", "1", "--max-steps", "40", "--workers", "1", "--figures", "0", "--out", str(out)])
    log = read_records(out / "records.jsonl")
    records = [r.record for r in log.results]
    assert log.identity["settings"]["suite"]["scenes_dir"] == str(scans)
    assert len(records) == 4 and {r["method"] for r in records} == {"RandomExp-GT", "Oracle-GT"}
    assert {Path(r["scene"]).name for r in records} == {"room_a.glb#0", "room_b.glb#0"}
    chair = [r for r in records if r["method"] == "Oracle-GT" and r["goal"] == "chair"]
    assert chair and all(r["success"] for r in chair)  # a 4 x 3 m room, the chair in sight: the Oracle finds it
    report = (out / "report.md").read_text()
    assert f"2 episodes in 2 scan floors of {scans} (b/room_b.glb#0, room_a.glb#0)" in report
    # the same command resumes (nothing to run), and its records are unchanged
    eval_main(["--config", str(out / "config.yaml")])
    assert [r.record for r in read_records(out / "records.jsonl").results] == records
    capsys.readouterr()


def test_scan_report_of_a_directory(scans, tmp_path, capsys):
    from datagen.world.scan_report import main as report_main

    out = tmp_path / "report"
    report_main([str(scans), "--out", str(out)])
    text = capsys.readouterr().out
    assert "[scan-report] 2 scan(s), 2 floor(s) ->" in text
    md = (out / "report.md").read_text()
    assert "| room_a | 0.00 |" in md and "| bed 1, chair 1 | chair, bed | - | 0 / 0 |" in md
    floors = json.loads((out / "report.json").read_text())
    assert [f["floors"][0]["reachable_targets"] for f in floors] == [["chair", "bed"]] * 2
    assert all(Path(f["floors"][0]["png"]).stat().st_size > 10_000 for f in floors)


def test_scan_report_stops_on_a_misread_scan(tmp_path, capsys):
    from test_scan_checks import mp3d_house

    from datagen.world.scan_report import main as report_main

    ply = mp3d_house(tmp_path, shift=1)
    with pytest.raises(SystemExit):
        report_main([str(ply.with_suffix(".house")), "--out", str(tmp_path / "r")])
    err = capsys.readouterr().err
    assert str(ply) in err and "off-by-1" in err


def test_a_store_of_floors_with_nothing_to_find_warns(tmp_path, capsys):
    from datagen.dataset.generate import run
    from datagen.dataset.inspect_store import label_counts, label_warnings
    from datagen.dataset.inspect_store import main as inspect_main

    scans = tmp_path / "bare"
    scans.mkdir()
    _write_scan_room(scans, "room")  # then relabelled: its chair and bed are cabinets
    side = scans / "room.labels.json"
    doc = json.loads(side.read_text())
    doc["nodes"].update(chair="cabinet", bed="cabinet")
    side.write_text(json.dumps(doc))
    out = tmp_path / "bare.zarr"
    run(out, dataclasses.replace(TINY, world=DEFAULT_WORLD, num_shards=1, scenes_dir=str(scans)), workers=1, progress=False)
    assert "no target category has a findable instance" in capsys.readouterr().err
    hist, finite = label_counts(out)
    assert hist.sum() > 0 and finite.sum() == 0
    (warning,) = label_warnings(hist, finite)
    assert warning.startswith("no sampled B_exp cell has a finite ground truth for any target")
    inspect_main([str(out)])
    assert "warning: no sampled B_exp cell has a finite ground truth" in capsys.readouterr().err


def test_label_warnings_name_a_target_all_in_the_last_bin():
    import numpy as np

    from datagen.dataset.inspect_store import label_warnings

    hist = np.array([[5, 5, 0, 0, 0]] * 5 + [[0, 0, 0, 0, 10]])
    finite = np.array([10] * 5 + [3])
    assert label_warnings(hist, finite) == ["target 'tv': all 10 sampled B_exp cells are in the last bin [8, inf] (3 of them finite)"]
    assert label_warnings(np.zeros((6, 5), int), np.zeros(6, int)) == []


def test_a_ply_with_a_sidecar_is_found_and_a_sidecar_wins(tmp_path):
    import numpy as np
    import trimesh

    parts = [((-0.1, -0.1, -0.05), (4.1, 3.1, 0.0), "floor"), ((0.5, 0.5, 0), (0.95, 0.95, 0.9), "chair")]
    meshes = [trimesh.creation.box(bounds=np.array([lo, hi])) for lo, hi, _ in parts]
    labels = [name for (_, _, name), m in zip(parts, meshes) for _ in m.faces]
    # a ScanNet-named PLY whose user wrote a sidecar: x.labels.ply -> x.labels.json
    ply = tmp_path / "scene0001_00_vh_clean_2.labels.ply"
    trimesh.util.concatenate(meshes).export(ply)
    (tmp_path / "scene0001_00_vh_clean_2.labels.json").write_text(json.dumps(
        {"format": "distnav-scan-labels", "version": 1, "up_axis": "z", "face_labels": labels}))
    assert find_scans(tmp_path) == [ply] and scan_format(ply) == "labelled-mesh"
    (floor,) = scan_floors(str(tmp_path))
    assert [o.category for o in load_scan_floor(*floor).objects] == ["chair"]


def test_floor_counts_are_cached_by_the_scans_files(tmp_path, monkeypatch):
    from datagen.world import scan_dir

    _write_scan_room(tmp_path, "room")
    glb = tmp_path / "room.glb"
    assert scan_dir.floor_count(glb) == 1
    cache = scan_dir._cache_file()
    assert cache.is_file() and str(glb.resolve()) in cache.read_text()
    loads = []
    monkeypatch.setattr(scan_dir, "_scenes", lambda p, c: loads.append(p) or ())
    assert scan_dir.floor_count(glb) == 1 and loads == []  # read from the cache
    side = tmp_path / "room.labels.json"
    side.write_text(side.read_text() + " ")  # the sidecar changed: counted again
    assert scan_dir.floor_count(glb) == 0 and loads == [str(glb)]


def test_a_store_is_not_resumed_on_a_changed_floor_list(tmp_path):
    from datagen.dataset.generate import run
    from datagen.dataset.lock import StoreFolderError

    scans = tmp_path / "scans"
    scans.mkdir()
    _write_scan_room(scans, "room_b")
    out = tmp_path / "s.zarr"
    cfg = dataclasses.replace(TINY, world=DEFAULT_WORLD, num_shards=1, scenes_dir=str(scans))
    run(out, cfg, workers=1, progress=False)
    _write_scan_room(scans, "room_a")  # sorts first: house key 0 is now another floor
    with pytest.raises(StoreFolderError, match=r"made on 1 scan floors, the scan directory now holds 2"):
        run(out, dataclasses.replace(TINY, world=DEFAULT_WORLD, num_shards=1, scenes_dir=str(scans)), workers=1, progress=False)


def test_procedural_and_scan_stores_train_together(scans, tiny_model_store, tmp_path):
    import torch

    from datagen.dataset.generate import run
    from model.train.datamodule import DistanceDataModule

    scan_store = tmp_path / "scans.zarr"
    run(scan_store, dataclasses.replace(TINY, world=DEFAULT_WORLD, num_shards=None, scenes_dir=str(scans)), workers=1, progress=False)
    dm = DistanceDataModule(stores=[str(tiny_model_store), str(scan_store)], num_workers=0, batch_size=2,
                            val_fraction=0.0, augment=False, pin_memory=False)
    dm.setup("fit")
    batches = list(dm.train_dataloader())
    n = sum(len(b[0]) if isinstance(b, (tuple, list)) else len(next(iter(b.values()))) for b in batches)
    assert n == 4 * 2 + 2 * TINY.samples_per_shard  # every sample of both stores, once
    first = batches[0][0] if isinstance(batches[0], (tuple, list)) else next(iter(batches[0].values()))
    assert torch.is_tensor(first) and first.shape[-2:] == (240, 240)

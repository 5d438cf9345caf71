"""One directory holding a scan of every format goes through scan-report, data and eval
with no code of the user's: the files are those the format tests write."""

from __future__ import annotations

import dataclasses
import json
from pathlib import Path

import pytest
from test_datagen import TINY, _write_scan_room  # tests/ is on sys.path under pytest
from test_scan_checks import mp3d_house
from test_scans_hm3d_replica import replica_scene, vertex_colour_scan
from test_scans_scannet import write_scan

from datagen.dataset.generate import run
from datagen.dataset.store import open_store
from datagen.world.scan_dir import find_scans, scan_floors
from datagen.world.scan_report import main as report_main
from datagen.world.worlds import DEFAULT_WORLD
from navigator.eval.evaluate import main as eval_main
from navigator.eval.records import read_records

FORMATS = ["matterport", "scannet", "hm3d", "replica", "labelled-mesh"]


@pytest.fixture(scope="module")
def every_format(tmp_path_factory) -> Path:
    root = tmp_path_factory.mktemp("formats")
    for sub in ("mp3d", "scannet", "hm3d", "replica", "mesh"):
        (root / sub).mkdir()
    mp3d_house(root / "mp3d")
    write_scan(root / "scannet")
    vertex_colour_scan(root / "hm3d")
    replica_scene(root / "replica")
    _write_scan_room(root / "mesh", "room")
    return root


def test_every_format_is_found_and_reported(every_format, tmp_path, capsys):
    from datagen.world.scans import scan_format

    found = find_scans(every_format)
    assert sorted(scan_format(p) for p in found) == sorted(FORMATS)
    floors = scan_floors(str(every_format))
    assert len(floors) == 5
    report_main([str(every_format), "--out", str(tmp_path / "r")])
    reports = json.loads((tmp_path / "r" / "report.json").read_text())
    assert sorted(r["format"] for r in reports) == sorted(FORMATS)
    for r in reports:
        (floor,) = r["floors"]
        assert floor["traversable_m2"] > 0 and floor["reachable_targets"], (r["path"], floor)
        assert Path(floor["png"]).is_file()
    capsys.readouterr()


def test_every_format_goes_through_data_and_eval(every_format, tmp_path, capsys):
    out = tmp_path / "store.zarr"
    summary = run(out, dataclasses.replace(TINY, world=DEFAULT_WORLD, num_shards=None, scenes_dir=str(every_format)), workers=1, progress=False)
    assert summary["houses"] == 5
    root = open_store(out)
    assert [Path(p).parent.name for p, _ in root.attrs["scan_floors"]] == ["hm3d", "mesh", "mp3d", "replica", "scannet"]
    ev = tmp_path / "eval"
    eval_main(["--scenes-dir", str(every_format), "--methods", "Oracle", "--semantics", "gt_map", "--episodes-per-house", "1",
               "--max-steps", "150", "--workers", "1", "--figures", "0", "--out", str(ev)])
    records = [r.record for r in read_records(ev / "records.jsonl").results]
    assert sorted(Path(r["scene"]).parent.name for r in records) == ["hm3d", "mesh", "mp3d", "replica", "scannet"]
    # rooms of a few m^2; two starts lie in 10 cm slivers between furniture and wall, where 30 deg turns
    # and 0.25 m steps cannot get out (reports/2026-12-17-real-scans.md)
    assert sum(r["success"] for r in records) >= 3
    assert "5 episodes in 5 scan floors of" in (ev / "report.md").read_text()


def test_a_floor_without_episodes_is_named_in_the_report(tmp_path, capsys):
    scans = tmp_path / "scans"
    scans.mkdir()
    _write_scan_room(scans, "room")
    _write_scan_room(scans, "bare")  # relabelled below: nothing to find
    side = scans / "bare.labels.json"
    doc = json.loads(side.read_text())
    doc["nodes"].update(chair="cabinet", bed="cabinet")
    side.write_text(json.dumps(doc))
    ev = tmp_path / "eval"
    eval_main(["--scenes-dir", str(scans), "--methods", "RandomExp", "--semantics", "gt", "--episodes-per-house", "1",
               "--max-steps", "5", "--workers", "1", "--figures", "0", "--out", str(ev)])
    assert "1 of its 2 floors yield no episode (no findable goal with a start >= 2 m from it): bare.glb#0" \
        in (ev / "report.md").read_text()
    err = capsys.readouterr().err
    assert "bare.glb#0: warning: bare: no target category has a findable instance the agent can reach" in err


def test_strict_stops_data_and_eval_on_a_floor_with_nothing_to_find(tmp_path, capsys):
    from datagen.dataset.generate import main as data_main

    scans = tmp_path / "scans"
    scans.mkdir()
    _write_scan_room(scans, "bare")
    side = scans / "bare.labels.json"
    doc = json.loads(side.read_text())
    doc["nodes"].update(chair="cabinet", bed="cabinet")
    side.write_text(json.dumps(doc))
    with pytest.raises(SystemExit):
        data_main(["--scenes-dir", str(scans), "--out", str(tmp_path / "s.zarr"), "--workers", "1", "--strict"])
    assert "import checks failed (strict)" in capsys.readouterr().err and not (tmp_path / "s.zarr").exists()
    with pytest.raises(SystemExit):
        eval_main(["--scenes-dir", str(scans), "--methods", "RandomExp", "--out", str(tmp_path / "e"), "--strict"])
    assert "no target category has a findable instance" in capsys.readouterr().err and not (tmp_path / "e").exists()

"""`make data`: shards, determinism across workers and backends, kill-and-resume, bad input."""

from __future__ import annotations

import dataclasses
import json
import os
import signal
import subprocess
import sys
import time
from pathlib import Path

import numpy as np
import pytest
import zarr

from datagen.dataset.generate import DataGenConfig, generate_shard, ground_truth, run
from datagen.dataset.inspect_store import bin_histograms, complete_indices, describe, sample_grid_png
from datagen.dataset.store import FORMAT_VERSION, HouseGTCache, crop_gt, open_store, unpack_maps
from datagen.explore.mapper import MapperConfig
from datagen.world.geodesic import findable_distance_maps, findable_ids, target_distance_maps
from datagen.world.houses import generate_house_with_topdown, house_seed
from datagen.world.window import crop_window
from datagen.world.worlds import DEFAULT_WORLD

TARGET_INDEX = {"chair": 0, "couch": 1, "potted plant": 2, "bed": 3, "toilet": 4, "tv": 5}

TINY = DataGenConfig(world="small", num_shards=3, episodes_per_shard=1, steps_per_episode=16, sample_every_steps=8, frontier_fraction=0.5)
ARRAYS = ("maps", "window_rc", "agent_rc", "pose", "house", "episode", "step")


def read_all(path: Path) -> dict[str, np.ndarray]:
    root = open_store(path)
    out = {name: root[name][...] for name in ARRAYS}
    out["complete"] = root["complete"][...]
    for seed in root["gt"]:
        out[f"gt/{seed}"] = root["gt"][seed][...]
    return out


@pytest.fixture(scope="module")
def tiny_store(tmp_path_factory) -> Path:
    out = tmp_path_factory.mktemp("data") / "tiny.zarr"
    run(out, TINY, workers=1, progress=False)
    return out


def test_store_holds_every_sample_once_with_its_metadata(tiny_store):
    root = open_store(tiny_store)
    assert root.attrs["format_version"] == FORMAT_VERSION
    assert root.attrs["config"] == dataclasses.asdict(TINY)
    assert root["complete"][...].all()
    n = TINY.num_samples
    assert root["maps"].shape == (n, 17 * 240 * 240 // 8)
    assert root["maps"].metadata.chunk_grid.chunk_shape[0] == TINY.samples_per_shard  # sharded
    ep = root["episode"][...]
    steps = root["step"][...]
    assert sorted(zip(ep.tolist(), steps.tolist())) == sorted({(int(e), int(s)) for e, s in zip(ep, steps)})
    assert set(steps.tolist()) == {8, 16}
    houses = root["house"][...]
    assert set(houses.tolist()) == {house_seed("train", i) for i in range(TINY.num_shards)}
    info = describe(tiny_store)
    assert info["samples"] == n and info["houses"] == TINY.num_shards


def test_local_gt_is_the_crop_of_the_house_ground_truth_under_the_map(tiny_store):
    """A GT cell and the map cell under it describe the same world point: the agent stands
    where the stored pose says, on a cell whose GT matches a fresh ground-truth computation."""
    root = open_store(tiny_store)
    cache = HouseGTCache(root)
    i = 1
    seed = int(root["house"][i])
    scene, td = generate_house_with_topdown(seed)
    fresh = findable_distance_maps(scene, td, MapperConfig().semantic_band_m, TINY.min_band_overlap_m)  # the default gt_targets
    local = cache.local_gt(seed, root["window_rc"][i])
    assert local.shape == (6, 240, 240)
    wr, wc = root["window_rc"][i]
    ar, ac = root["agent_rc"][i]
    # the agent's local cell maps to the house-grid cell that contains its world position
    x, y, _ = root["pose"][i]
    hr, hc = td.grid.cell_index(np.array([x, y]))
    assert (int(ar) + wr, int(ac) + wc) == (hr, hc)
    np.testing.assert_allclose(local[:, int(ar), int(ac)], fresh[:, hr, hc], rtol=2e-3, atol=1e-3)
    # and the agent is on traversable floor, where every reachable target is finite
    present = np.isfinite(fresh[:, td.traversable]).any(1)
    assert np.isfinite(local[present, int(ar), int(ac)]).all()
    # the map's obstacles sit on GT obstacle cells (within a cell): same frame
    m = unpack_maps(root["maps"][i])
    obs_r, obs_c = np.nonzero(m[0])
    assert len(obs_r) > 20
    on = td.obstacle[np.clip(obs_r + wr, 0, td.grid.shape[0] - 1), np.clip(obs_c + wc, 0, td.grid.shape[1] - 1)]
    import cv2

    grown = cv2.dilate(td.obstacle.astype(np.uint8), np.ones((3, 3), np.uint8)).astype(bool)
    on = grown[np.clip(obs_r + wr, 0, td.grid.shape[0] - 1), np.clip(obs_c + wc, 0, td.grid.shape[1] - 1)]
    assert on.mean() > 0.97


def test_crop_pads_outside_the_house_with_inf():
    gt = np.arange(2 * 4 * 5, dtype=np.float32).reshape(2, 4, 5)
    out = crop_gt(gt, (-1, 3), 3)
    assert np.isinf(out[:, 0]).all() and np.isinf(out[:, :, 2]).all()
    np.testing.assert_array_equal(out[:, 1:, :2], gt[:, 0:2, 3:5])


def test_crop_window_keeps_dtype_and_pads_any_side_with_the_fill():
    a = np.arange(3 * 4, dtype=np.uint8).reshape(1, 3, 4)
    out = crop_window(a, (2, -1), 3)  # one row in, the first column left of the array
    assert out.dtype == np.uint8 and out.shape == (1, 3, 3)
    np.testing.assert_array_equal(out[0, 0], [0, 8, 9])
    assert (out[0, 1:] == 0).all()
    assert (crop_window(a, (5, 5), 2, fill=7) == 7).all()  # wholly outside
    np.testing.assert_array_equal(crop_window(a[0], (0, 0), 3), a[0, :, :3])  # 2-D too


def test_same_dataset_bit_for_bit_whatever_the_worker_count(tiny_store, tmp_path):
    out = tmp_path / "two.zarr"
    run(out, TINY, workers=2, progress=False)
    a, b = read_all(tiny_store), read_all(out)
    assert a.keys() == b.keys()
    for k in a:
        np.testing.assert_array_equal(a[k], b[k], err_msg=k)


def test_ray_backend_makes_the_same_dataset(tiny_store, tmp_path):
    import ray  # installed with the [ray] extra, which `make test` installs

    out = tmp_path / "ray.zarr"
    try:
        run(out, TINY, workers=2, backend="ray", progress=False)
    finally:
        ray.shutdown()
    a, b = read_all(tiny_store), read_all(out)
    for k in a:
        np.testing.assert_array_equal(a[k], b[k], err_msg=k)


def test_killed_run_resumes_to_every_sample_exactly_once(tiny_store, tmp_path):
    """SIGKILL a run after its first shard is complete; the rerun finishes the store, and the
    result equals an uninterrupted run bit for bit (no torn shard, no sample twice)."""
    out = tmp_path / "killed.zarr"
    cfg = dataclasses.replace(TINY, num_shards=3)
    args = [sys.executable, "-m", "datagen.dataset.generate", "--out", str(out), "--workers", "1"]
    for k, v in dataclasses.asdict(cfg).items():
        args += [f"--{k.replace('_', '-')}", str(v)]
    proc = subprocess.Popen(args, stdout=subprocess.DEVNULL, stderr=subprocess.DEVNULL, cwd=Path(__file__).parents[1])
    deadline = time.time() + 120
    try:
        while time.time() < deadline:
            if (out / "zarr.json").exists():
                try:
                    done = zarr.open_group(str(out), mode="r")["complete"][...]
                except Exception:
                    done = np.zeros(1, bool)
                if done.any():
                    break
            time.sleep(0.05)
        os.kill(proc.pid, signal.SIGKILL)
    finally:
        proc.wait()
    root = open_store(out)
    killed_at = root["complete"][...]
    assert 1 <= killed_at.sum() < cfg.num_shards, "the kill should land mid-run"
    # readers see only the complete shards
    assert len(complete_indices(root)) == killed_at.sum() * cfg.samples_per_shard
    summary = run(out, cfg, workers=1, progress=False)
    assert summary["shards_this_run"] == cfg.num_shards - killed_at.sum()
    a, b = read_all(tiny_store), read_all(out)
    for k in a:
        np.testing.assert_array_equal(a[k], b[k], err_msg=k)


def test_resume_with_another_config_is_refused_and_loses_nothing(tiny_store, tmp_path):
    before = read_all(tiny_store)
    with pytest.raises(ValueError, match="another config.*sample_every_steps"):
        run(tiny_store, dataclasses.replace(TINY, sample_every_steps=4), progress=False)
    after = read_all(tiny_store)
    for k in before:
        np.testing.assert_array_equal(before[k], after[k])


def test_a_store_of_another_datagen_version_is_not_resumed(tiny_store, tmp_path):
    import shutil

    copy = tmp_path / "old.zarr"
    shutil.copytree(tiny_store, copy)
    root = zarr.open_group(str(copy), mode="r+")
    root.attrs["datagen_version"] = "0"
    with pytest.raises(ValueError, match="data generation version '0'"):
        run(copy, TINY, progress=False)


def test_bad_stores_get_clear_errors(tmp_path, tiny_store):
    with pytest.raises(FileNotFoundError, match="no Zarr store"):
        open_store(tmp_path / "missing.zarr")
    other = zarr.open_group(str(tmp_path / "other.zarr"), mode="w")
    other.attrs["format"] = "something-else"
    with pytest.raises(ValueError, match="not a distnav dataset"):
        open_store(tmp_path / "other.zarr")
    old = zarr.open_group(str(tmp_path / "old.zarr"), mode="w")
    old.attrs.update({"format": "distnav-dataset", "format_version": 0})
    with pytest.raises(ValueError, match="format_version 0"):
        open_store(tmp_path / "old.zarr")
    with pytest.raises(ValueError, match="exceed split 'val'"):
        DataGenConfig(world="small", split="val", first_house=99_990, num_shards=20)
    with pytest.raises(ValueError, match="split must be one of"):
        DataGenConfig(world="small", split="holdout")


def test_inspect_histograms_and_png(tiny_store, tmp_path):
    hist = bin_histograms(tiny_store, max_samples=4)
    assert set(hist) == {"chair", "couch", "potted plant", "bed", "toilet", "tv"}
    assert all(len(v) == 5 and sum(v) > 0 for v in hist.values())
    png = sample_grid_png(tiny_store, tmp_path / "grid.png", rows=2)
    assert png.stat().st_size > 10_000


def test_generate_shard_is_pure_and_seeded():
    a = generate_shard(TINY, 1)
    b = generate_shard(TINY, 1)
    for k in a.samples:
        np.testing.assert_array_equal(a.samples[k], b.samples[k])
    c = generate_shard(dataclasses.replace(TINY, seed=1), 1)
    assert not np.array_equal(a.samples["pose"], c.samples["pose"])
    assert MapperConfig().local_size_cells == 240
    assert json.dumps(dataclasses.asdict(TINY))


def _write_scan_room(folder: Path, name: str) -> None:
    """A 4 x 3 m walled room with a chair and a bed, as a z-up GLB with a node sidecar."""
    import trimesh

    def box(lo, hi):
        m = trimesh.creation.box(extents=np.subtract(hi, lo))
        m.apply_translation(np.add(lo, hi) / 2)
        return m

    sc = trimesh.Scene()
    parts = {
        "floor": box([-0.1, -0.1, -0.05], [4.1, 3.1, 0.0]),
        "wall_s": box([-0.1, -0.1, 0], [4.1, 0.0, 2.5]), "wall_n": box([-0.1, 3.0, 0], [4.1, 3.1, 2.5]),
        "wall_w": box([-0.1, -0.1, 0], [0.0, 3.1, 2.5]), "wall_e": box([4.0, -0.1, 0], [4.1, 3.1, 2.5]),
        "chair": box([0.5, 0.5, 0], [0.95, 0.95, 0.9]), "bed": box([2.2, 1.0, 0], [3.9, 2.9, 0.55]),
    }
    for node, mesh in parts.items():
        sc.add_geometry(mesh, node_name=node, geom_name=node)
    sc.export(folder / f"{name}.glb")
    labels = {"floor": "floor", "chair": "chair", "bed": "bed", **{k: "wall" for k in parts if k.startswith("wall")}}
    (folder / f"{name}.labels.json").write_text(json.dumps({"format": "distnav-scan-labels", "version": 1, "up_axis": "z", "nodes": labels}))


def test_data_from_a_directory_of_imported_scans(tmp_path):
    scans = tmp_path / "scans"
    scans.mkdir()
    for name in ("room_a", "room_b"):
        _write_scan_room(scans, name)
    cfg = dataclasses.replace(TINY, world=DEFAULT_WORLD, num_shards=2, scenes_dir=str(scans))
    out = tmp_path / "scans.zarr"
    summary = run(out, cfg, workers=1, progress=False)
    assert summary["samples"] == cfg.num_samples and summary["houses"] == 2
    root = open_store(out)
    assert [Path(p).name for p, _ in root.attrs["scan_floors"]] == ["room_a.glb", "room_b.glb"]
    gt = root["gt"]["0"][...].astype(np.float32)
    assert np.isfinite(gt[TARGET_INDEX["chair"]]).any() and np.isinf(gt[TARGET_INDEX["tv"]]).all()
    m = unpack_maps(root["maps"][0])
    assert m[0].any() and m[1].any()


def test_scene_directory_errors_name_it(tmp_path):
    with pytest.raises(FileNotFoundError, match="scene directory not found: .*nowhere"):
        DataGenConfig(scenes_dir=str(tmp_path / "nowhere"), num_shards=1)
    empty = tmp_path / "empty"
    empty.mkdir()
    with pytest.raises(ValueError, match="no scans in .*empty"):
        DataGenConfig(scenes_dir=str(empty), num_shards=1)


def _counter_room(kit, with_counter_plant: bool = True):
    kit.floor(-3.0, -1.0, 3.0, 1.0)
    counter = kit.obj(None, (-2.0, 0.0), (1.0, 0.6, 0.9), kind="counter")
    if with_counter_plant:  # wholly above the 0.25 .. 0.89 m band
        kit.obj("potted plant", (-2.0, 0.0), (0.2, 0.2, 0.3), z0=0.9, support=counter, kind="small_plant")
        kit.obj("tv", (0.0, -0.9), (0.8, 0.08, 0.5), z0=1.2, kind="tv")  # hung on the wall, above the band
    kit.obj("potted plant", (2.5, 0.0), (0.4, 0.4, 1.0), kind="potted_plant")
    kit.obj("chair", (0.0, 0.7), (0.45, 0.45, 0.9))
    return kit.build()


def test_ground_truth_measures_to_the_findable_instances(scene_kit):
    """The default training ground truth counts only the instances a mapper can record (in
    its semantic band): the counter plant is no target, the floor plant is; the tv hung
    above the band leaves no tv at all. Checked against the plain ground truth of the same
    room without them; gt_targets="all" keeps every instance."""
    from datagen.world.topdown import compute_topdown

    scene = _counter_room(scene_kit())
    td = compute_topdown(scene)
    plain = _counter_room(scene_kit(), with_counter_plant=False)
    want = target_distance_maps(plain, compute_topdown(plain))
    mcfg = MapperConfig()
    got = ground_truth(DataGenConfig(world="small"), scene, td, mcfg)
    p, tv = TARGET_INDEX["potted plant"], TARGET_INDEX["tv"]
    np.testing.assert_allclose(got[p], want[p], atol=1e-5)
    np.testing.assert_array_equal(got[TARGET_INDEX["chair"]], want[TARGET_INDEX["chair"]])
    assert np.isinf(got[tv]).all() and got.dtype == np.float32
    every = ground_truth(DataGenConfig(world="small", gt_targets="all"), scene, td, mcfg)
    np.testing.assert_array_equal(every, target_distance_maps(scene, td))
    assert np.isfinite(every[tv]).any() and (every[p] < got[p] - 1.0).any()  # the counter plant is nearer
    # the band follows the mapper: a camera raised to 1.5 m sees the counter plant and the tv
    from datagen.world.camera import CameraConfig

    tall_cam = MapperConfig(camera=CameraConfig(height_m=1.5))
    np.testing.assert_array_equal(ground_truth(DataGenConfig(world="small"), scene, td, tall_cam), every)
    assert len(findable_ids(scene, "potted plant", (0.25, 0.89), 0.1)) == 1


def test_ground_truth_options_are_validated():
    with pytest.raises(ValueError, match="gt_targets"):
        DataGenConfig(world="small", gt_targets="some")
    with pytest.raises(ValueError, match="min_band_overlap_m"):
        DataGenConfig(world="small", min_band_overlap_m=-0.1)
    with pytest.raises(ValueError, match="band_m"):
        findable_ids(None, "chair", (0.9, 0.25), 0.1)

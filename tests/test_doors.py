"""DEF's door classifier (issue 22): labels against hand-placed doors, the data stage, a
tiny training that beats chance on held-out houses, the export, and Ours-DEF in the evaluator."""

from __future__ import annotations

import numpy as np
import pytest
import torch

from datagen.dataset.door_data import DoorDataConfig, house_frames, make_door_store, open_door_store
from datagen.world.camera import CameraConfig, Pose
from datagen.world.doors_view import door_cells, door_pixels
from datagen.world.simulator import SimConfig, Simulator
from datagen.world.topdown import compute_topdown
from model.door_net import DoorNet, DoorNetConfig, load_door_export, save_door_export


def doorway_kit(kit_factory):
    """Two rooms along x split by a wall at x = 3 with a 1 m opening at y in [-0.5, 0.5]."""
    kit = kit_factory()
    kit.floor(-2.5, -3.0, 9.0, 3.0)
    kit.wall(2.95, -3.0, 3.05, -0.5)
    kit.wall(2.95, 0.5, 3.05, 3.0)
    kit.door([(2.95, -0.5), (3.05, -0.5), (3.05, 0.5), (2.95, 0.5)])
    return kit


@pytest.mark.parametrize("x_m, heading, in_view", [
    (1.5, 0.0, True),      # 1.5 m in front of the opening, facing it
    (1.5, 180.0, False),   # facing away
    (1.5, 90.0, False),    # side-on: the opening outside the 79 deg view
    (-0.8, 0.0, False),    # 3.8 m away: beyond the 3 m range
])
def test_door_labels_against_a_hand_placed_door(scene_kit, x_m, heading, in_view):
    scene = doorway_kit(scene_kit).build()
    td = compute_topdown(scene)
    sim = Simulator(scene, td, SimConfig(), rng=np.random.default_rng(0))
    obs = sim.reset(Pose(x_m, 0.0, heading))
    hits = door_pixels(door_cells(td, 2), td.grid, obs.depth_m, obs.pose, CameraConfig(), max_range_m=3.0)
    assert (hits >= 4) == in_view
    far = door_pixels(door_cells(td, 2), td.grid, obs.depth_m, obs.pose, CameraConfig(), max_range_m=5.0)
    assert far >= hits


def test_house_frames_are_seeded_and_labelled():
    cfg = DoorDataConfig(world="small", num_houses=1, frames_per_house=6)
    a, b = house_frames(cfg, 0), house_frames(cfg, 0)
    for k in a:
        np.testing.assert_array_equal(a[k], b[k])
    assert a["rgb"].shape == (6, 120, 160, 3) and set(np.unique(a["label"])) <= {0, 1}
    np.testing.assert_array_equal(a["label"], a["door_pixels"] >= cfg.min_pixels)
    with pytest.raises(ValueError, match="max_range_m"):
        DoorDataConfig(max_range_m=0.0)


@pytest.fixture(scope="module")
def door_stores(tmp_path_factory):
    root = tmp_path_factory.mktemp("doors")
    train = make_door_store(root / "train", DoorDataConfig(world="small", num_houses=24, frames_per_house=20), progress=False)
    val = make_door_store(root / "val", DoorDataConfig(world="small", split="val", num_houses=8, frames_per_house=20),
                          progress=False)
    assert 0.2 < train["positive_share"] < 0.8 and 0.2 < val["positive_share"] < 0.8
    return root / "train", root / "val"


def test_a_tiny_classifier_beats_chance_on_held_out_houses(door_stores, tmp_path):
    from model.train.doors import main

    train, val = door_stores
    export = tmp_path / "export"
    main(["fit", "--seed_everything=0", "--trainer.max_epochs=6", "--trainer.accelerator=cpu", "--trainer.logger=false",
          "--trainer.enable_checkpointing=false", "--trainer.enable_progress_bar=false", "--model.width=8",
          f"--data.train_store={train}", f"--data.val_store={val}", "--data.batch_size=32", f"--export_dir={export}",
          f"--trainer.default_root_dir={tmp_path}"])
    net, doc = load_door_export(export)
    root = open_door_store(val)
    labels = np.asarray(root["label"][...])
    with torch.inference_mode():
        p = torch.sigmoid(net(torch.from_numpy(np.asarray(root["rgb"][...])))).numpy()
    accuracy = float(((p >= 0.5) == labels).mean())
    chance = max(labels.mean(), 1 - labels.mean())
    print(f"door classifier: accuracy {accuracy:.3f}, majority class {chance:.3f}")
    assert accuracy > chance + 0.05, (accuracy, chance)
    assert doc["provenance"]["metrics"]["val_accuracy"] == pytest.approx(accuracy, abs=1e-6)
    from model.door_net import door_metrics

    with torch.inference_mode():
        m = door_metrics(net, np.asarray(root["rgb"][...]), labels)
    assert m["accuracy"] == pytest.approx(accuracy, abs=1e-4) and m["frames"] == len(labels)
    assert 0 < m["precision"] <= 1 and 0 < m["recall"] <= 1


def test_door_export_round_trip_and_errors(tmp_path):
    net = DoorNet(DoorNetConfig(width=4)).eval()
    save_door_export(net, tmp_path / "e", {"command": "test"})
    back, doc = load_door_export(tmp_path / "e")
    x = torch.randint(0, 255, (2, 120, 160, 3), dtype=torch.uint8)
    with torch.inference_mode():
        torch.testing.assert_close(back(x), net(x))
    assert doc["network"]["width"] == 4
    (tmp_path / "e" / "model.safetensors").write_bytes(b"junk")
    with pytest.raises(ValueError, match="sha256"):
        load_door_export(tmp_path / "e")
    with pytest.raises(FileNotFoundError, match="missing config.json and model.safetensors"):
        load_door_export(tmp_path / "nowhere")
    with pytest.raises(ValueError, match=r"expects \(N, 120, 160, 3\)"):
        back(torch.zeros(1, 60, 80, 3, dtype=torch.uint8))


def test_ours_def_with_a_learned_classifier_beside_the_door_masks(tmp_path):
    from navigator.eval.evaluate import main as eval_main
    from navigator.eval.records import read_records

    save_door_export(DoorNet(DoorNetConfig(width=4)).eval(), tmp_path / "doors")
    out = tmp_path / "eval"
    eval_main(["--world", "small", "--methods", "Ours-DEF", "Ours-DEF-oracle", "--semantics", "detector", "--houses", "1",
               "--episodes-per-house", "1", "--max-steps", "12", "--workers", "1", "--figures", "0",
               "--door-export", str(tmp_path / "doors"), "--out", str(out)])
    log = read_records(out / "records.jsonl")
    assert {r.record["method"] for r in log.results} == {"Ours-DEF", "Ours-DEF-oracle"}
    assert log.identity["exports"][str(tmp_path / "doors")]["kind"] == "door classifier"
    report = (out / "report.md").read_text()
    assert "Ours-DEF's door classifier: `" in report and "Ours-DEF − Ours-DEF-oracle" in report


def test_door_metrics_command(door_stores, tmp_path, capsys):
    import json

    from model.door_net import main as metrics_main

    save_door_export(DoorNet(DoorNetConfig(width=4)).eval(), tmp_path / "e")
    metrics_main([str(tmp_path / "e"), str(door_stores[1])])
    row = json.loads(capsys.readouterr().out.splitlines()[-1])
    assert row["frames"] == 160 and row["store"] == str(door_stores[1])
    assert {"accuracy", "precision", "recall", "majority_share"} <= set(row)
    with pytest.raises(SystemExit):
        metrics_main([str(tmp_path / "nowhere"), str(door_stores[1])])


def test_ours_def_oracle_needs_a_door_export_and_shares_ours_defs_seeds(tmp_path):
    from navigator.eval.episodes import EpisodeSpec
    from navigator.eval.runner import EvalConfig, episode_seed

    with pytest.raises(ValueError, match="Ours-DEF-oracle compares the door masks with a learned classifier"):
        EvalConfig(methods=("Ours-DEF", "Ours-DEF-oracle"))
    with pytest.raises(ValueError, match="Ours-DEF is not among the methods"):
        EvalConfig(methods=("Ours-CF",), door_export=str(tmp_path))
    spec = EpisodeSpec(110000101, 1100001, "chair", (1.0, 2.0, 0.0), 3.0)
    assert episode_seed(spec, "Ours-DEF-oracle") == episode_seed(spec, "Ours-DEF") != episode_seed(spec, "Ours-CF")
    assert episode_seed(spec, "Ours-DEF-oracle-GT") == episode_seed(spec, "Ours-DEF-GT")


def test_a_killed_door_stores_leftover_is_removed(tmp_path):
    dead = tmp_path / "s.creating-999999999"
    dead.mkdir()
    make_door_store(tmp_path / "s", DoorDataConfig(world="small", num_houses=1, frames_per_house=2), progress=False)
    assert not dead.exists() and open_door_store(tmp_path / "s").attrs["frames"] == 2


def test_the_shipped_door_classifier_loads_and_sees_doors():
    """data/exports/shipped_doors is committed (TRAINING.md: 0.856 accuracy on 100 test
    houses); on frames of two validation houses it beats the majority class."""
    from pathlib import Path

    net, doc = load_door_export(Path(__file__).parents[1] / "data" / "exports" / "shipped_doors")
    assert doc["provenance"]["command"].startswith("distnav train-doors")
    cfg = DoorDataConfig(world="mp3d", split="val", num_houses=2, frames_per_house=24, first_house=60)
    frames = [house_frames(cfg, i) for i in range(2)]
    rgb = np.concatenate([f["rgb"] for f in frames])
    labels = np.concatenate([f["label"] for f in frames]).astype(bool)
    with torch.inference_mode():
        p = torch.sigmoid(net(torch.from_numpy(rgb))).numpy()
    assert ((p >= 0.5) == labels).mean() > max(labels.mean(), 1 - labels.mean())

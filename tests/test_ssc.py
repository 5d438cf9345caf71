"""SSCExp (issue 22): completion labels against a hand-built house, a tiny training and its
export, the completion's distance, and SSCExp rows in the evaluator."""

from __future__ import annotations

import numpy as np
import pytest
import torch

from datagen.world.geodesic import target_distance_maps
from datagen.world.topdown import GridSpec, compute_topdown, object_footprint
from model.completion import load_completion_export, save_completion_export
from model.network import DistanceUNet, UNetConfig
from model.train.completion import completion_labels
from navigator.agent.distance import CompletionDistance


def test_completion_labels_are_the_footprints_and_their_supports(scene_kit):
    kit = scene_kit()
    kit.floor(0.0, 0.0, 6.0, 4.0)
    kit.obj("bed", (1.5, 2.0), (1.6, 2.0, 0.55))
    table = kit.obj(None, (4.5, 1.0), (1.0, 0.8, 0.75), kind="table")
    kit.obj("potted plant", (4.5, 1.0), (0.3, 0.3, 0.5), z0=0.75, support=table)
    scene = kit.build()
    td = compute_topdown(scene)
    labels = completion_labels(torch.from_numpy(target_distance_maps(scene, td)))[None].numpy()[0]
    bed, plant = labels[3].astype(bool), labels[2].astype(bool)
    np.testing.assert_array_equal(bed, object_footprint(scene, 0, td.grid))
    np.testing.assert_array_equal(plant, object_footprint(scene, 1, td.grid) | object_footprint(scene, 2, td.grid))
    assert not labels[[0, 1, 4, 5]].any()  # no chair, couch, toilet or tv


def test_completion_distance_is_metres_to_the_nearest_completed_goal_cell():
    net = DistanceUNet(UNetConfig(num_bins=0, width=4)).eval()
    src = CompletionDistance(net, {}, bf16=False, threshold=2.0)  # p never >= 2: only the map's own cells count
    local = np.zeros((17, 240, 240), np.float32)
    local[2 + 3, 100, 120] = 1  # a bed cell on the map
    pred = src.predict(local, GridSpec((0.0, 0.0), (240, 240), 0.05))
    v = pred.target_value_m(3)
    assert v[100, 120] == 0 and v[100, 140] == pytest.approx(1.0, abs=0.02)  # 20 cells, 1 m
    assert np.isinf(pred.value_m[0]).all()  # no chair anywhere: every cell far


def test_tiny_completion_training_exports_and_loads(tiny_model_store, tmp_path):
    from model.train.completion import main

    export = tmp_path / "ssc"
    main(["fit", "--seed_everything=0", "--trainer.max_steps=3", "--trainer.accelerator=cpu", "--trainer.logger=false",
          "--trainer.enable_checkpointing=false", "--trainer.enable_progress_bar=false", "--trainer.limit_val_batches=1",
          "--trainer.num_sanity_val_steps=0", "--model.width=4", f"--data.stores=[{tiny_model_store}]",
          "--data.num_workers=0", "--data.batch_size=1", "--data.val_fraction=0.5", f"--export_dir={export}",
          f"--trainer.default_root_dir={tmp_path}"])
    net, doc = load_completion_export(export)
    assert doc["provenance"]["global_step"] == 3 and "val_iou" in doc["provenance"]["metrics"]
    out = net(torch.zeros(1, 17, 240, 240))
    assert out.shape == (1, 6, 240, 240)
    (export / "model.safetensors").write_bytes(b"x")
    with pytest.raises(ValueError, match="sha256"):
        load_completion_export(export)
    with pytest.raises(ValueError, match="num_bins 0"):
        save_completion_export(DistanceUNet(UNetConfig(width=4)), tmp_path / "bad")


def test_sscexp_rows_in_the_evaluator(tmp_path, learned_baseline_rows):
    save_completion_export(DistanceUNet(UNetConfig(num_bins=0, width=4)).eval(), tmp_path / "ssc")
    learned_baseline_rows("SSCExp", "--ssc-export", tmp_path / "ssc", max_steps=10)

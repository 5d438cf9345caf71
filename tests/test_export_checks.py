"""Checked exports and checkpoints (model/export.py, model/train/module.py load_checkpoint,
model/train/export_ckpt.py, navigator/agent/compat.py): every load error names the file;
a truncated or corrupt model.safetensors, a missing or mistyped config.json field, an
edited camera, cell size, target order or partition are each an error naming the field and
both values; the shipped (older) export still loads; a Navigator refuses an export made
for another camera; training checkpoints load weights-only through init_from and
export_ckpt, and one that pickles code is refused, the code never run."""

from __future__ import annotations

import json
import os
import pathlib
import shutil
from pathlib import Path

import pytest
import torch
from safetensors.torch import load_file, save_file

import model.train.export_ckpt as export_ckpt_mod
from datagen.explore.mapper import MapperConfig
from datagen.spec import SPEC, check_spec
from datagen.world.bins import DEFAULT_PARTITION_M
from datagen.world.camera import CameraConfig
from model.export import WEIGHTS_METADATA_KEY, ExportConfig, load_export, save_export
from model.network import DistanceUNet, UNetConfig
from navigator.agent.compat import check_export_fits
from navigator.agent.config import NavigatorConfig
from navigator.agent.navigator import Navigator

REPO = Path(__file__).resolve().parents[1]
SHIPPED = REPO / "data" / "exports" / "shipped"


def tiny_export(folder: Path, regression: bool = False, seed: int = 0) -> Path:
    torch.manual_seed(seed)
    cfg = UNetConfig(width=4, num_bins=0 if regression else 5)
    net = DistanceUNet(cfg).eval()
    return save_export(net, folder, ExportConfig(network=cfg, partition_m=None if regression else DEFAULT_PARTITION_M))


@pytest.fixture
def export(tmp_path) -> Path:
    return tiny_export(tmp_path / "export")


def edit(folder: Path, fn) -> Path:
    p = folder / "config.json"
    d = json.loads(p.read_text())
    fn(d)
    p.write_text(json.dumps(d))
    return p


def refused(folder: Path, *parts: str) -> str:
    """load_export's error, checked to hold each of `parts` (literally)."""
    with pytest.raises(ValueError) as e:
        load_export(folder)
    msg = str(e.value)
    for part in parts:
        assert part in msg, (part, msg)
    return msg


# -- model.safetensors ------------------------------------------------------------------------
@pytest.mark.parametrize("keep", ["half", "header", "7 bytes", "empty"])
def test_a_truncated_weights_file_is_an_error_naming_it(export, keep):
    w = export / "model.safetensors"
    data = w.read_bytes()
    header = 8 + int.from_bytes(data[:8], "little")
    w.write_bytes(data[: {"half": len(data) // 2, "header": header, "7 bytes": 7, "empty": 0}[keep]])
    refused(export, f"{w}: not a readable safetensors file", "truncated or corrupt")


def test_a_corrupt_header_is_an_error_naming_the_file(export):
    w = export / "model.safetensors"
    data = bytearray(w.read_bytes())
    data[8:20] = b"#" * 12  # the JSON header
    w.write_bytes(bytes(data))
    refused(export, f"{w}: not a readable safetensors file")


def test_a_flipped_weight_byte_fails_the_recorded_sha256(export):
    w = export / "model.safetensors"
    data = bytearray(w.read_bytes())
    data[-10] ^= 0x40  # inside the last tensor: safetensors itself cannot tell
    w.write_bytes(bytes(data))
    refused(export, f"{w}: sha256 ", "recorded in config.json", "corrupt")


def test_weights_of_another_save_are_refused(tmp_path, export):
    other = tiny_export(tmp_path / "other", seed=1)
    shutil.copy(other / "model.safetensors", export / "model.safetensors")
    refused(export, "sha256", "not from one save_export")


def test_an_export_without_the_sha256_or_the_weights_record_still_loads_and_names_a_truncated_file(export):
    """What an export made before both were recorded looks like (data/exports/shipped)."""
    w = export / "model.safetensors"
    save_file(load_file(str(w)), str(w), metadata={"format": "distnav-export"})
    edit(export, lambda d: d.pop("weights_sha256"))
    load_export(export)
    w.write_bytes(w.read_bytes()[:-100])
    refused(export, f"{w}: not a readable safetensors file")


# -- config.json: presence and types ---------------------------------------------------------------------
@pytest.mark.parametrize("name", ["network", "partition_m", "target_categories", "map_channels", "cell_size_m",
                                  "local_size_cells", "camera", "network.width", "network.num_bins"])
def test_a_missing_field_is_named_with_the_path(export, name):
    def drop(d):
        *parent, last = name.split(".")
        (d[parent[0]] if parent else d).pop(last)

    p = edit(export, drop)
    refused(export, f"{p}: missing field '{name}'")


@pytest.mark.parametrize(
    "name, value, received",
    [
        ("cell_size_m", "0.05", "str '0.05'"), ("cell_size_m", True, "bool True"), ("local_size_cells", 240.5, "float 240.5"),
        ("target_categories", "chair", "str 'chair'"), ("map_channels", [1, 2], "list [1, 2]"),
        ("network", 5, "int 5"), ("network.width", "4", "str '4'"), ("network.context_dilations", "2", "str '2'"),
        ("partition_m", "inf", "str 'inf'"), ("camera", [79.0], "list [79.0]"), ("spec", 5, "int 5"),
        ("provenance", [], "list []"), ("max_distance_m", None, "NoneType None"),
    ],
)
def test_a_value_of_the_wrong_type_is_named_by_field(export, name, value, received):
    def put(d):
        *parent, last = name.split(".")
        (d[parent[0]] if parent else d)[last] = value

    p = edit(export, put)
    refused(export, f"{p}: field '{name}' must be", f"got {received}")


def test_other_config_json_faults_name_the_file(export):
    p = export / "config.json"
    edit(export, lambda d: d["partition_m"].__setitem__(1, "two"))
    refused(export, f"{p}: field 'partition_m' must hold numbers", "'two'")
    edit(export, lambda d: d["partition_m"].__setitem__(1, 2.0))
    edit(export, lambda d: d["network"].update(depth=3))
    refused(export, f"{p}: field 'network' has unknown keys ['depth']")
    p.write_text("[1, 2]")
    refused(export, f"{p}: not a distnav export (a JSON object expected, got list)")
    p.write_bytes(b"\xff\xfe\x00garbage")
    refused(export, f"{p}: not valid JSON")


# -- config.json: the spec and the weights' meaning ------------------------------------------------------
def test_an_edited_camera_is_refused_with_or_without_a_recorded_spec(export):
    p = export / "config.json"
    edit(export, lambda d: d["camera"].update(hfov_deg=90.0))
    refused(export, str(p), "camera.hfov_deg: recorded 90.0, running 79.0")
    edit(export, lambda d: d["spec"]["camera"].update(hfov_deg=90.0))  # both edited alike: still refused
    refused(export, "1 difference: camera.hfov_deg: recorded 90.0, running 79.0")
    edit(export, lambda d: d.pop("spec"))  # as an export older than the recorded spec
    refused(export, "camera.hfov_deg: recorded 90.0, running 79.0")
    edit(export, lambda d: (d["camera"].update(hfov_deg=79.0), d["camera"].pop("max_depth_m"), d["camera"].update(fx=500.0)))
    refused(export, "camera.fx: recorded 500.0, not in the running spec", "camera.max_depth_m: not recorded (running 5.0)")


@pytest.mark.parametrize(
    "fn, parts",
    [
        (lambda d: d.update(cell_size_m=0.1), ["map.cell_size_m: recorded 0.1, running 0.05"]),
        (lambda d: d.update(local_size_cells=120), ["map.local_size_cells: recorded 120, running 240"]),
        (lambda d: d.update(target_categories=["couch", "chair", *d["target_categories"][2:]]),
         ["categories.targets: recorded ['couch', 'chair',", "running ['chair', 'couch',"]),
        (lambda d: d.update(map_channels=[*d["map_channels"][:-2], "bottle", "cup"]), ["categories.map_channels: recorded"]),
        (lambda d: d["spec"]["agent"].update(turn_deg=45.0), ["agent.turn_deg: recorded 45.0, running 30.0"]),
    ],
)
def test_an_edited_spec_field_is_refused_naming_both_values(export, fn, parts):
    p = edit(export, fn)
    refused(export, f"{p} was made with another spec", *parts)


def test_an_edited_partition_of_the_same_bin_count_is_refused(export):
    p = edit(export, lambda d: d.update(partition_m=[0.5, 2.0, 4.0, 8.0, "inf"]))
    refused(export, f"{p} is not the config the weights in model.safetensors were saved with",
            "partition_m: config.json [0.5, 2.0, 4.0, 8.0, 'inf'], the weights' [1.0, 2.0, 4.0, 8.0, 'inf']")
    edit(export, lambda d: d.update(partition_m=[1.0, 2.0, "inf"]))  # another count: the head says so first
    refused(export, "3 bins, the network 5")


def test_an_edited_regression_maximum_is_refused_and_provenance_may_change(tmp_path):
    folder = tiny_export(tmp_path / "reg", regression=True)
    raw = json.loads((folder / "config.json").read_text())
    meta = json.loads(load_file_metadata(folder / "model.safetensors")[WEIGHTS_METADATA_KEY])
    assert meta["partition_m"] is None and meta["max_distance_m"] == 12.0 == raw["max_distance_m"]
    edit(folder, lambda d: d["provenance"].update(note="read by people, not by the network"))
    assert load_export(folder)[1].provenance["note"].startswith("read")
    edit(folder, lambda d: d.update(max_distance_m=8.0))
    refused(folder, "max_distance_m: config.json 8.0, the weights' 12.0")


def load_file_metadata(path: Path) -> dict:
    from safetensors import safe_open

    with safe_open(str(path), framework="pt") as f:
        return f.metadata()


def test_check_spec_with_a_whole_section_names_the_fields_it_lacks():
    cam = {k: v for k, v in SPEC.to_json()["camera"].items() if k != "hfov_deg"}
    check_spec(None, "x", fields={f"camera.{k}": v for k, v in SPEC.to_json()["camera"].items()}, whole=("camera",))
    with pytest.raises(ValueError, match=r"x .*1 difference: camera\.hfov_deg: not recorded \(running 79\.0\)"):
        check_spec(None, "x", fields={f"camera.{k}": v for k, v in cam.items()}, whole=("camera",))
    check_spec(None, "x", fields={f"camera.{k}": v for k, v in cam.items()})  # not whole: filled from the running spec


# -- the shipped export ------------------------------------------------------------------------------------
def test_the_shipped_export_is_older_and_still_loads_checked(tmp_path):
    raw = json.loads((SHIPPED / "config.json").read_text())
    assert "spec" not in raw and "weights_sha256" not in raw
    assert WEIGHTS_METADATA_KEY not in load_file_metadata(SHIPPED / "model.safetensors")
    net, cfg = load_export(SHIPPED)
    assert cfg.spec is None and cfg.network.context_dilations == (2, 4, 8) and not net.training
    copy = tmp_path / "shipped"
    shutil.copytree(SHIPPED, copy)
    edit(copy, lambda d: d["camera"].update(height_m=1.2))  # its own fields are still checked
    refused(copy, "camera.height_m: recorded 1.2, running 0.88")
    edit(copy, lambda d: d["camera"].update(height_m=0.88))
    w = copy / "model.safetensors"
    w.write_bytes(w.read_bytes()[: 1 << 20])
    refused(copy, f"{w}: not a readable safetensors file")


# -- the navigator's camera -----------------------------------------------------------------------------------
def test_a_navigator_refuses_an_export_for_another_camera_or_map(export):
    Navigator.from_export(export, strategy="cf")  # the default camera: fits
    other = NavigatorConfig(mapper=MapperConfig(camera=CameraConfig(hfov_deg=90.0)))
    with pytest.raises(ValueError) as e:
        Navigator.from_export(export, config=other)
    assert f"export {export}" in str(e.value) and "camera.hfov_deg: export 79.0, navigator 90.0" in str(e.value)
    small = NavigatorConfig(mapper=MapperConfig(local_size_cells=120))
    with pytest.raises(ValueError, match="local_size_cells: export 240, navigator 120"):
        Navigator.from_export(export, config=small)
    _, cfg = load_export(export)
    partial = ExportConfig(network=cfg.network, partition_m=cfg.partition_m,
                           camera={k: v for k, v in cfg.camera.items() if k != "map_stride"})
    with pytest.raises(ValueError, match=r"camera\.map_stride: export '\(not recorded\)', navigator 4"):
        check_export_fits(partial, MapperConfig(), "x")


# -- training checkpoints, weights-only ---------------------------------------------------------------------
class Payload:
    """An object whose unpickling runs a shell command (touching a marker file)."""

    def __init__(self, marker: Path):
        self.marker = marker

    def __reduce__(self):
        return (os.system, (f"touch {self.marker}",))


class Custom:
    """A plain class instance: unpickling it imports and builds an arbitrary class."""

    def __init__(self):
        self.value = 3


def fit_checkpoint(store: Path, root: Path) -> Path:
    """The checkpoint of a tiny LightningCLI fit (2 batches, width 4)."""
    from model.train.cli import main

    main(args=[
        "fit", "--model.width=4", f"--data.stores=[{store}]", "--data.num_workers=0", "--data.batch_size=1",
        "--data.pin_memory=false", "--trainer.limit_train_batches=2", "--trainer.limit_val_batches=1",
        "--trainer.max_epochs=1", f"--trainer.default_root_dir={root}", "--trainer.enable_progress_bar=false",
        "--trainer.enable_model_summary=false", "--trainer.logger=false",
    ])
    (ckpt,) = root.rglob("*.ckpt")
    return ckpt


def hand_made_checkpoint(path: Path, **extra) -> Path:
    """What a DistanceModel checkpoint holds for init_from and export_ckpt, made by hand
    (no training run), with `extra` hyperparameters."""
    net = DistanceUNet(UNetConfig(width=4))
    torch.save({"state_dict": {f"net.{k}": v for k, v in net.state_dict().items()}, "global_step": 2,
                "hyper_parameters": {"width": 4, **extra}, "datamodule_hyper_parameters": {"stores": ["x.zarr"]}}, path)
    return path


def test_a_training_checkpoint_loads_weights_only_through_init_from_and_export_ckpt(tiny_model_store, tmp_path, monkeypatch):
    """One test, so that one xdist worker alone pays for the fit."""
    from model.train.module import DistanceModel, UnsafeCheckpointError

    checkpoint = fit_checkpoint(tiny_model_store, tmp_path / "fit")
    # it pickles nothing beyond tensors and plain values: torch's weights-only load reads it as it is
    assert torch.serialization.get_unsafe_globals_in_checkpoint(checkpoint) == []
    ck = torch.load(checkpoint, map_location="cpu", weights_only=True)
    assert ck["hyper_parameters"]["width"] == 4 and "datamodule_hyper_parameters" in ck
    state = ck["state_dict"]
    calls = []
    real_load = torch.load

    def spy(*args, **kwargs):
        calls.append(kwargs.get("weights_only"))
        return real_load(*args, **kwargs)

    monkeypatch.setattr(torch, "load", spy)
    model = DistanceModel(width=4, context_dilations=[2], init_from=str(checkpoint))
    assert model.new_weights and all(k.startswith("context.0.") for k in model.new_weights)
    assert torch.equal(model.net.state_dict()["head.weight"], state["net.head.weight"])
    net, cfg = load_export(export_ckpt_mod.export_checkpoint(checkpoint, tmp_path / "exp", limit_val_batches=1,
                                                             precision="32-true"))
    assert all(torch.equal(v, state[f"net.{k}"]) for k, v in net.state_dict().items())
    assert cfg.provenance["checkpoint"] == str(checkpoint) and cfg.provenance["global_step"] == 2
    assert len(calls) == 3 and all(c is True for c in calls), calls  # init_from, export_ckpt, Lightning's
    # the same checkpoint with one pickled payload more is refused by both, the payload never run
    marker = tmp_path / "ran"
    ck["hyper_parameters"]["note"] = Payload(marker)
    torch.save(ck, tmp_path / "bad.ckpt")
    with pytest.raises(UnsafeCheckpointError, match="posix.system"):
        DistanceModel(width=4, init_from=str(tmp_path / "bad.ckpt"))
    with pytest.raises(UnsafeCheckpointError, match="posix.system"):
        export_ckpt_mod.export_checkpoint(tmp_path / "bad.ckpt", tmp_path / "exp2")
    assert not marker.exists()


@pytest.mark.parametrize("kind", ["os.system", "custom class"])
def test_a_checkpoint_that_pickles_code_is_refused_and_never_run(tmp_path, kind):
    from model.train.module import DistanceModel, UnsafeCheckpointError

    marker = tmp_path / "ran"
    bad = hand_made_checkpoint(tmp_path / "bad.ckpt", note=Payload(marker) if kind == "os.system" else Custom())
    hand_made_checkpoint(tmp_path / "good.ckpt")
    DistanceModel(width=4, init_from=str(tmp_path / "good.ckpt"))  # the same without the object loads
    name = "posix.system" if kind == "os.system" else "Custom"
    with pytest.raises(UnsafeCheckpointError, match=rf"init_from {bad}: refused, it pickles \[.*{name}"):
        DistanceModel(width=4, init_from=str(bad))
    with pytest.raises(UnsafeCheckpointError, match=rf"checkpoint {bad}: refused, it pickles \[.*{name}"):
        export_ckpt_mod.export_checkpoint(bad, tmp_path / "exp")
    assert not marker.exists() and not (tmp_path / "exp").exists()


def test_lightning_load_from_checkpoint_in_export_ckpt_is_weights_only_too(tmp_path, monkeypatch):
    """As if the file changed after export_ckpt's own check: Lightning's load refuses it."""
    from model.train.module import UnsafeCheckpointError

    marker = tmp_path / "ran"
    bad = hand_made_checkpoint(tmp_path / "bad.ckpt", note=Payload(marker))
    monkeypatch.setattr(export_ckpt_mod, "load_checkpoint", lambda path: {"datamodule_hyper_parameters": {}})
    with pytest.raises(UnsafeCheckpointError, match=rf"checkpoint {bad}: refused by the weights-only load"):
        export_ckpt_mod.export_checkpoint(bad, tmp_path / "exp")
    assert not marker.exists()


def test_path_hyperparameters_load_and_an_unreadable_checkpoint_is_named(tmp_path):
    from model.train.module import load_checkpoint

    paths = hand_made_checkpoint(tmp_path / "paths.ckpt", stores=[pathlib.Path("data/datasets/default")])  # made in Python
    assert load_checkpoint(paths)["hyper_parameters"]["stores"] == [Path("data/datasets/default")]
    cut = tmp_path / "cut.ckpt"
    cut.write_bytes(paths.read_bytes()[:5000])
    with pytest.raises(ValueError, match=rf"checkpoint {cut}: not a readable checkpoint"):
        load_checkpoint(cut)
    with pytest.raises(ValueError, match=rf"checkpoint {cut}: not a readable checkpoint"):
        export_ckpt_mod.export_checkpoint(cut, tmp_path / "exp")
    torch.save([1, 2], tmp_path / "list.ckpt")
    with pytest.raises(ValueError, match="holds a list, not a dict"):
        load_checkpoint(tmp_path / "list.ckpt")

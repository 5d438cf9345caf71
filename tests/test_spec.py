"""datagen/spec.py: DESIGN.md's numbers in one place, validated, recorded and compared."""

from __future__ import annotations

import inspect
import json
import math
from dataclasses import asdict, replace
from pathlib import Path

import pytest

from datagen.spec import (
    ACTION_NAMES,
    SPEC,
    Action,
    AgentSpec,
    CameraSpec,
    CategorySpec,
    MapSpec,
    Spec,
    check_spec,
    spec_differences,
    spec_from_fields,
)

ROOT = Path(__file__).parents[1]
TRACKED_EXPORT = ROOT / "data" / "exports" / "shipped"


def test_the_defaults_are_the_numbers_of_design_md():
    m, cam, a, c = SPEC.map, SPEC.camera, SPEC.agent, SPEC.categories
    assert (m.cell_size_m, m.global_size_cells, m.local_size_cells, m.recenter_every_steps) == (0.05, 480, 240, 25)
    assert m.frontier_radius_m == 1.0 and m.obstacle_min_height_m == 0.25 and SPEC.obstacle_max_height_m == 0.89
    assert (cam.height_m, cam.hfov_deg, cam.width_px, cam.height_px, cam.map_stride) == (0.88, 79.0, 640, 480, 4)
    assert (cam.min_depth_m, cam.max_depth_m) == (0.5, 5.0)
    assert (a.radius_m, a.height_m, a.forward_step_m, a.turn_deg) == (0.18, 0.88, 0.25, 30.0)
    assert (a.max_steps, a.success_distance_m) == (500, 1.0)
    assert c.semantic == ("chair", "couch", "potted plant", "bed", "toilet", "tv", "dining-table", "oven", "sink",
                          "refrigerator", "book", "clock", "vase", "cup", "bottle")
    assert c.targets == c.semantic[:6]
    assert c.map_channels == ("obstacle", "explored", *c.semantic) and len(c.map_channels) == 17
    assert SPEC.default_partition_m == (1.0, 2.0, 4.0, 8.0, math.inf)
    assert [int(x) for x in Action] == [0, 1, 2, 3]
    assert ACTION_NAMES == ("STOP", "MOVE_FORWARD", "TURN_LEFT", "TURN_RIGHT")


@pytest.mark.parametrize(
    "make, match",
    [
        (lambda: MapSpec(cell_size_m=-0.05), "cell_size_m"),
        (lambda: MapSpec(cell_size_m=0.0), "cell_size_m"),
        (lambda: MapSpec(local_size_cells=481), "exceeds global_size_cells"),
        (lambda: MapSpec(local_size_cells=240.0), "int"),
        (lambda: MapSpec(recenter_every_steps=0), "recenter_every_steps"),
        (lambda: MapSpec(frontier_radius_m=math.inf), "frontier_radius_m"),
        (lambda: MapSpec(obstacle_min_height_m=-0.1), "obstacle_min_height_m"),
        (lambda: CameraSpec(hfov_deg=180.0), "hfov_deg"),
        (lambda: CameraSpec(map_stride=3), "map_stride"),
        (lambda: CameraSpec(min_depth_m=5.0), "min_depth_m"),
        (lambda: AgentSpec(radius_m=0.0), "radius_m"),
        (lambda: AgentSpec(max_steps=0), "max_steps"),
        (lambda: AgentSpec(turn_deg=360.0), "turn_deg"),
        (lambda: CategorySpec(targets=("chair", "sofa")), "not among the semantic categories"),
        (lambda: CategorySpec(targets=()), "not among"),
        (lambda: CategorySpec(targets=("couch", "chair")), "first 2 semantic categories"),
        (lambda: CategorySpec(semantic=("chair", "chair", "tv")), "repeated"),
        (lambda: CategorySpec(semantic=("obstacle", "chair"), targets=("obstacle",)), "avoid"),
        (lambda: Spec(default_partition_m=(1.0, 2.0, 4.0)), "end with inf"),
        (lambda: Spec(default_partition_m=(2.0, 1.0, math.inf)), "increase strictly"),
        (lambda: Spec(default_partition_m=(math.inf,)), "2 to 255 bins"),
        (lambda: Spec(map=MapSpec(obstacle_min_height_m=0.95)), "obstacle band"),
        (lambda: Spec(camera=CameraSpec(height_m=1.2)), "above the agent"),
    ],
)
def test_bad_values_are_refused(make, match):
    with pytest.raises(ValueError, match=match):
        make()


def test_the_spec_is_frozen():
    with pytest.raises(AttributeError):
        SPEC.map.cell_size_m = 0.1  # type: ignore[misc]


def test_to_json_from_json_round_trip():
    d = SPEC.to_json()
    text = json.dumps(d)  # plain JSON: inf as "inf"
    assert '"inf"' in text and "Infinity" not in text
    assert Spec.from_json(json.loads(text)) == SPEC
    other = Spec(map=MapSpec(cell_size_m=0.1, local_size_cells=120), default_partition_m=(1.0, math.inf))
    assert Spec.from_json(json.loads(json.dumps(other.to_json()))) == other
    bad = SPEC.to_json()
    bad["categories"]["map_channels"] = list(reversed(bad["categories"]["map_channels"]))
    with pytest.raises(ValueError, match="categories.map_channels"):
        Spec.from_json(bad)
    with pytest.raises(ValueError, match="unknown spec fields"):
        Spec.from_json({**SPEC.to_json(), "extra": 1})
    with pytest.raises(ValueError, match="not a spec"):
        Spec.from_json({"map": {}})


def test_spec_differences_is_empty_for_an_equal_spec():
    assert spec_differences(SPEC.to_json()) == []
    assert spec_differences(json.loads(json.dumps(SPEC.to_json())), Spec()) == []
    assert spec_differences(asdict(SPEC) | {"categories": SPEC.to_json()["categories"]}) == []  # tuples, float inf


def test_spec_differences_names_every_difference_by_path_with_both_values():
    d = SPEC.to_json()
    d["map"]["cell_size_m"] = 0.1
    d["camera"]["hfov_deg"] = 90.0
    d["categories"]["targets"] = ["chair"]
    d["default_partition_m"] = [1.0, "inf"]
    del d["agent"]["max_steps"]
    d["map"]["new_field"] = 3
    diffs = spec_differences(d)
    assert len(diffs) == 6, diffs
    text = "\n".join(diffs)
    assert "map.cell_size_m: recorded 0.1, running 0.05" in text
    assert "camera.hfov_deg: recorded 90.0, running 79.0" in text
    assert "categories.targets: recorded ['chair'], running ['chair', 'couch'" in text
    assert "default_partition_m: recorded [1.0, 'inf'], running [1.0, 2.0, 4.0, 8.0, 'inf']" in text
    assert "agent.max_steps: not recorded (running 500)" in text
    assert "map.new_field: recorded 3, not in the running spec" in text
    # a missing section names each of its fields; the running spec may be another one
    d = SPEC.to_json()
    del d["agent"]
    assert sorted(x.split(":")[0] for x in spec_differences(d)) == sorted(f"agent.{k}" for k in asdict(SPEC.agent))
    assert spec_differences(SPEC.to_json(), Spec(agent=AgentSpec(max_steps=1000))) == [
        "agent.max_steps: recorded 500, running 1000"
    ]


def test_check_spec_names_the_place_and_every_difference():
    check_spec(SPEC.to_json(), "x.zarr")  # equal: no error
    d = SPEC.to_json()
    d["map"]["local_size_cells"] = 120
    d["agent"]["radius_m"] = 0.2
    with pytest.raises(ValueError, match=r"x\.zarr .*2 differences.*agent\.radius_m.*map\.local_size_cells"):
        check_spec(d, "x.zarr")
    # separately recorded fields are compared the same way
    with pytest.raises(ValueError, match=r"y\.json .*map\.cell_size_m: recorded 0\.1"):
        check_spec(SPEC.to_json(), "y.json", fields={"map.cell_size_m": 0.1})
    assert spec_differences(spec_from_fields({"map.cell_size_m": 0.05, "categories.targets": SPEC.categories.targets})) == []
    # data made before the spec was recorded: its fields alone
    check_spec(None, "old.zarr", fields={"map.cell_size_m": 0.05, "map.local_size_cells": 240})
    with pytest.raises(ValueError, match=r"old\.zarr .*1 difference: map\.local_size_cells: recorded 120, running 240"):
        check_spec(None, "old.zarr", fields={"map.cell_size_m": 0.05, "map.local_size_cells": 120})


# -- stores and exports record the spec and are checked against it ------------------------------


def _zarr_attrs(store: Path, fn) -> None:
    p = store / "zarr.json"
    meta = json.loads(p.read_text())
    fn(meta["attributes"])
    p.write_text(json.dumps(meta))


def test_a_store_records_the_spec_and_one_that_differs_does_not_open(tmp_path):
    from datagen.dataset.store import StoreLayout, create_store, open_store

    path = tmp_path / "s.zarr"
    create_store(path, StoreLayout(num_shards=1, samples_per_shard=1), {})
    root = open_store(path)
    assert root.attrs["spec"] == SPEC.to_json()
    assert root.attrs["cell_size_m"] == 0.05 and root.attrs["local_size_cells"] == 240  # older readers' attributes
    _zarr_attrs(path, lambda a: a["spec"]["map"].update(cell_size_m=0.1))
    with pytest.raises(ValueError, match=rf"{path} .*map\.cell_size_m: recorded 0\.1, running 0\.05"):
        open_store(path)
    # a store made before the spec was recorded: its own attributes are checked
    _zarr_attrs(path, lambda a: a.pop("spec"))
    open_store(path)
    _zarr_attrs(path, lambda a: a.update(target_categories=["chair"]))
    with pytest.raises(ValueError, match=rf"{path} .*categories\.targets: recorded \['chair'\]"):
        open_store(path)
    with pytest.raises(ValueError, match=r"map\.local_size_cells: recorded 120"):
        create_store(tmp_path / "small.zarr", StoreLayout(1, 1, local_size_cells=120), {})


def _tiny_export(folder: Path) -> Path:
    import torch

    from model.export import ExportConfig, save_export
    from model.network import DistanceUNet, UNetConfig

    torch.manual_seed(0)
    net = DistanceUNet(UNetConfig(width=4)).eval()
    return save_export(net, folder, ExportConfig(network=net.config, partition_m=SPEC.default_partition_m))


def _edit_export(folder: Path, fn) -> None:
    p = folder / "config.json"
    d = json.loads(p.read_text())
    fn(d)
    p.write_text(json.dumps(d))


def test_an_export_records_the_spec_and_one_that_differs_does_not_load(tmp_path):
    from model.export import load_export

    folder = _tiny_export(tmp_path / "e")
    assert json.loads((folder / "config.json").read_text())["spec"] == SPEC.to_json()
    assert load_export(folder)[1].spec == SPEC.to_json()
    _edit_export(folder, lambda d: d["spec"]["agent"].update(turn_deg=45.0))
    with pytest.raises(ValueError, match=r"config\.json .*agent\.turn_deg: recorded 45\.0, running 30\.0"):
        load_export(folder)
    _edit_export(folder, lambda d: d["spec"]["agent"].update(turn_deg=30.0))
    load_export(folder)
    # the export's own fields are checked too, with or without a recorded spec
    _edit_export(folder, lambda d: d.update(cell_size_m=0.1))
    with pytest.raises(ValueError, match=r"map\.cell_size_m: recorded 0\.1"):
        load_export(folder)
    _edit_export(folder, lambda d: (d.pop("spec"), d["camera"].update(hfov_deg=90.0)))
    with pytest.raises(ValueError, match=r"camera\.hfov_deg: recorded 90\.0.*map\.cell_size_m: recorded 0\.1"):
        load_export(folder)


def test_the_tracked_export_without_a_recorded_spec_still_loads():
    from model.export import load_export

    raw = json.loads((TRACKED_EXPORT / "config.json").read_text())
    assert "spec" not in raw  # made before the spec was recorded: checked on its own fields
    _, cfg = load_export(TRACKED_EXPORT)
    assert cfg.spec is None and cfg.cell_size_m == SPEC.map.cell_size_m


# -- every layer reads its defaults from the spec -----------------------------------------------


def _default(fn, name):
    return inspect.signature(fn).parameters[name].default


def test_every_config_default_is_the_spec_value():
    from datagen.dataset.store import StoreLayout, unpack_maps
    from datagen.explore.frontier import near_frontier_mask
    from datagen.explore.mapper import MapperConfig
    from datagen.explore.planner import PlannerConfig
    from datagen.world import bins, categories, simulator
    from datagen.world.camera import CameraConfig
    from datagen.world.simulator import SimConfig
    from datagen.world.topdown import TopDownConfig
    from model.export import ExportConfig
    from model.network import UNetConfig
    from navigator.agent.config import NavigatorConfig
    from navigator.eval.episodes import SuiteConfig
    from navigator.eval.oracles import OracleDistance

    m, a = SPEC.map, SPEC.agent
    assert asdict(CameraConfig()) == asdict(SPEC.camera)
    mc = MapperConfig()
    assert (mc.cell_size_m, mc.global_size_cells, mc.local_size_cells) == (m.cell_size_m, m.global_size_cells, m.local_size_cells)
    assert (mc.recenter_every_steps, mc.obstacle_min_height_m) == (m.recenter_every_steps, m.obstacle_min_height_m)
    assert mc.obstacle_max_height_m == SPEC.obstacle_max_height_m and asdict(mc.camera) == asdict(SPEC.camera)
    pc = PlannerConfig()
    assert (pc.cell_size_m, pc.agent_radius_m, pc.max_goal_steps) == (m.cell_size_m, a.radius_m, a.max_steps)
    td = TopDownConfig()
    assert (td.cell_size_m, td.agent_radius_m) == (m.cell_size_m, a.radius_m)
    assert (td.obstacle_min_height_m, td.obstacle_max_height_m) == (m.obstacle_min_height_m, SPEC.obstacle_max_height_m)
    lay = StoreLayout(1, 1)
    assert (lay.cell_size_m, lay.local_size_cells) == (m.cell_size_m, m.local_size_cells)
    assert _default(unpack_maps, "local_size_cells") == m.local_size_cells
    ec = ExportConfig(network=UNetConfig(), partition_m=SPEC.default_partition_m)
    assert (ec.cell_size_m, ec.local_size_cells, ec.frontier_radius_m) == (m.cell_size_m, m.local_size_cells, m.frontier_radius_m)
    assert (ec.target_categories, ec.map_channels) == (SPEC.categories.targets, SPEC.categories.map_channels)
    assert ec.camera == asdict(SPEC.camera) and ec.spec == SPEC.to_json()
    assert _default(near_frontier_mask, "radius_m") == m.frontier_radius_m
    assert _default(near_frontier_mask, "cell_size_m") == m.cell_size_m
    sc = SimConfig()
    assert (sc.forward_step_m, sc.turn_deg) == (a.forward_step_m, a.turn_deg)
    assert (simulator.STOP, simulator.MOVE_FORWARD, simulator.TURN_LEFT, simulator.TURN_RIGHT) == tuple(Action)
    su = SuiteConfig()
    assert (su.success_distance_m, su.max_steps) == (a.success_distance_m, a.max_steps)
    assert NavigatorConfig().frontier_radius_m == m.frontier_radius_m
    assert _default(OracleDistance, "local_size_cells") == m.local_size_cells
    assert categories.SEMANTIC_CATEGORIES == SPEC.categories.semantic
    assert categories.TARGET_CATEGORIES == SPEC.categories.targets
    assert categories.MAP_CHANNELS == SPEC.categories.map_channels
    assert bins.DEFAULT_PARTITION_M == SPEC.default_partition_m and bins.PAPER_PARTITIONS_M[0] == SPEC.default_partition_m
    assert replace(SPEC) == SPEC


def test_the_training_defaults_are_the_spec_values():
    from model.train.datamodule import DistanceDataModule
    from model.train.dataset import ShardSamples
    from model.train.module import DistanceModel

    assert _default(DistanceModel, "partition_m") == list(SPEC.default_partition_m)
    for fn in (DistanceModel, DistanceDataModule, ShardSamples):
        assert _default(fn, "frontier_radius_m") == SPEC.map.frontier_radius_m, fn

"""Shared fixtures: a tiny builder of hand-made labelled scenes (boxes on a floor slab), and the
small world's first test house with its suite episodes."""

from __future__ import annotations

import os
import tempfile
from types import SimpleNamespace

import numpy as np
import pytest

from datagen.world.categories import LABEL_FLOOR, LABEL_OTHER, LABEL_WALL, semantic_index
from datagen.world.geometry import MeshBuilder, rotation_z
from datagen.world.houses import house_seed
from datagen.world.scene import Door, Room, Scene, SceneObject
from navigator.eval.episodes import SuiteConfig, load_house, make_episodes

# The scan floor-count cache (datagen/world/scan_dir.py) of this test session, not the user's;
# set before any worker process is spawned, which inherits it.
os.environ.setdefault("DISTNAV_CACHE_DIR", tempfile.mkdtemp(prefix="distnav-test-cache-"))


class SceneKit:
    """Builds a small Scene by hand: a floor slab with its top at z = 0, walls, objects."""

    def __init__(self) -> None:
        self.builder = MeshBuilder()
        self.objects: list[SceneObject] = []
        self.rooms: list[Room] = []
        self.doors: list[Door] = []

    def floor(self, x0: float, y0: float, x1: float, y1: float, thickness: float = 0.05) -> None:
        self.builder.add_box(((x0 + x1) / 2, (y0 + y1) / 2, -thickness / 2), (x1 - x0, y1 - y0, thickness), LABEL_FLOOR)

    def box(self, x0, y0, x1, y1, z0, z1, label: int = LABEL_OTHER) -> None:
        """An axis-aligned structural box (object id -1)."""
        self.builder.add_box(((x0 + x1) / 2, (y0 + y1) / 2, (z0 + z1) / 2), (x1 - x0, y1 - y0, z1 - z0), label)

    def wall(self, x0, y0, x1, y1, height: float = 2.5) -> None:
        self.box(x0, y0, x1, y1, 0.0, height, LABEL_WALL)

    def raw(self, verts, faces, label: int, object_id: int = -1) -> None:
        self.builder.add(np.asarray(verts, float), np.asarray(faces, np.int64), label, object_id)

    def obj(self, category: str | None, center_xy, size, z0: float = 0.0, yaw: float = 0.0,
            support: int | None = None, kind: str | None = None) -> int:
        """An object box of `size` (length, depth, height) standing at z0; returns its id."""
        oid = len(self.objects)
        label = semantic_index(category) if category is not None else LABEL_OTHER
        cx, cy = center_xy
        self.builder.add_box((cx, cy, z0 + size[2] / 2), size, label, oid, yaw)
        corners = np.array([[sx * size[0] / 2, sy * size[1] / 2, 0.0] for sx in (-1, 1) for sy in (-1, 1)])
        xy = (corners @ rotation_z(yaw).T)[:, :2] + np.array([cx, cy])
        lo, hi = xy.min(0), xy.max(0)
        self.objects.append(SceneObject(
            oid, kind or category or "other", category, 0, (cx, cy, z0), yaw, tuple(size),
            (lo[0], lo[1], z0), (hi[0], hi[1], z0 + size[2]), support,
        ))
        return oid

    def room(self, polygon_xy, room_type: str = "room") -> None:
        self.rooms.append(Room(len(self.rooms), room_type, np.asarray(polygon_xy, float)))

    def door(self, polygon_xy, kind: str = "door", rooms=(-1, -1)) -> None:
        p = np.asarray(polygon_xy, float)
        c = p.mean(0)
        self.doors.append(Door(len(self.doors), kind, tuple(rooms), (float(c[0]), float(c[1])), 1.0, p))

    def build(self, name: str = "hand-made") -> Scene:
        mesh, labels, objects = self.builder.build()
        return Scene(name, mesh, labels, objects, self.rooms, self.doors, self.objects, "test")


@pytest.fixture
def scene_kit():
    """A factory: each call gives a fresh SceneKit."""
    return SceneKit


@pytest.fixture(scope="session")
def tiny_model_store(tmp_path_factory):
    """A tiny dataset store for the model tests, made once per test session (per xdist
    worker): 4 houses, one shard each, 2 samples per shard. Four, not three, so that a
    half/half house split still gives every rank of a 2-process DDP run a train and a
    validation shard."""
    from datagen.dataset.generate import DataGenConfig, run

    out = tmp_path_factory.mktemp("model_data") / "tiny.zarr"
    cfg = DataGenConfig(world="small", num_shards=4, episodes_per_shard=1, steps_per_episode=16, sample_every_steps=8)
    run(out, cfg, workers=1, progress=False)
    return out


@pytest.fixture
def learned_baseline_rows(tmp_path):
    """A check of a learned baseline's rows in the evaluator (SemExp, SSCExp): one tiny
    episode of `method` beside Ours-CF with the detector and the true map gives the four rows
    and the paired difference Ours-CF − `method`, and `method` without its export flag is
    refused."""
    def check(method: str, export_flag: str, export_dir, max_steps: int) -> None:
        from navigator.eval.evaluate import main as eval_main
        from navigator.eval.records import read_records

        out = tmp_path / "eval"
        eval_main(["--world", "small", "--methods", method, "Ours-CF", "--semantics", "detector", "gt_map", "--houses", "1",
                   "--episodes-per-house", "1", "--max-steps", str(max_steps), "--workers", "1", "--figures", "0",
                   export_flag, str(export_dir), "--out", str(out)])
        log = read_records(out / "records.jsonl")
        assert {r.record["method"] for r in log.results} == {method, f"{method}-GT", "Ours-CF", "Ours-CF-GT"}
        assert f"Ours-CF − {method}" in (out / "report.md").read_text()
        with pytest.raises(SystemExit):
            eval_main(["--methods", method, "--out", str(tmp_path / "refused")])  # no export flag

    return check


@pytest.fixture(scope="session")
def house():
    """The small world's first test house with its 3 suite episodes (300 steps), shared by the
    navigator tests that drive a real episode (read only); a module may define its own."""
    scene, td, gt = load_house(house_seed("test", 0), world="small")
    suite = SuiteConfig(world="small", num_houses=1, episodes_per_house=3, max_steps=300)
    return SimpleNamespace(scene=scene, td=td, gt=gt, suite=suite, episodes=make_episodes(suite))

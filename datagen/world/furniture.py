"""Furniture kinds: real sizes, which category they carry, and their 3D parts.

Every object is described by a `SceneObject` (kind, base position, yaw, size); `build`
turns that description into labelled boxes and cylinders, so geometry always follows
from the description. Local frame: x along the object's length, y along its depth with
the front facing +y, z up from its base.
"""

from __future__ import annotations

from dataclasses import dataclass

import numpy as np

from datagen.world.categories import LABEL_OTHER, semantic_index
from datagen.world.geometry import MeshBuilder, rotation_z
from datagen.world.scene import SceneObject


@dataclass(frozen=True)
class KindSpec:
    category: str | None  # semantic category, None for an unlabelled obstacle
    length_m: tuple[float, float]
    depth_m: tuple[float, float]
    height_m: tuple[float, float]
    shape: str  # which part builder below
    surfaces: tuple[float, ...] = ()  # heights (fractions of the object's height) small things stand on


KINDS: dict[str, KindSpec] = {
    # semantic categories
    "chair": KindSpec("chair", (0.42, 0.5), (0.45, 0.55), (0.8, 0.95), "chair"),
    "armchair": KindSpec("chair", (0.7, 0.9), (0.75, 0.9), (0.75, 0.9), "sofa"),
    "couch": KindSpec("couch", (1.6, 2.4), (0.85, 1.0), (0.75, 0.9), "sofa"),
    "bed": KindSpec("bed", (1.4, 1.8), (1.95, 2.1), (0.9, 1.2), "bed"),
    "toilet": KindSpec("toilet", (0.38, 0.45), (0.6, 0.7), (0.72, 0.8), "toilet"),
    "tv": KindSpec("tv", (0.8, 1.4), (0.05, 0.08), (0.5, 0.8), "panel"),
    "monitor": KindSpec("tv", (0.5, 0.7), (0.05, 0.08), (0.3, 0.45), "panel"),
    "potted_plant": KindSpec("potted plant", (0.35, 0.6), (0.35, 0.6), (0.7, 1.5), "plant"),
    "small_plant": KindSpec("potted plant", (0.15, 0.25), (0.15, 0.25), (0.25, 0.4), "plant"),
    "dining_table": KindSpec("dining-table", (1.2, 2.0), (0.8, 1.0), (0.73, 0.77), "table"),
    "oven": KindSpec("oven", (0.6, 0.6), (0.6, 0.65), (0.88, 0.92), "box"),
    "kitchen_sink": KindSpec("sink", (0.5, 0.8), (0.4, 0.45), (0.18, 0.22), "box"),
    "bathroom_sink": KindSpec("sink", (0.45, 0.55), (0.35, 0.42), (0.15, 0.2), "box"),
    "refrigerator": KindSpec("refrigerator", (0.6, 0.9), (0.65, 0.75), (1.7, 1.95), "box"),
    "book": KindSpec("book", (0.15, 0.22), (0.2, 0.28), (0.03, 0.06), "box"),
    "clock": KindSpec("clock", (0.15, 0.3), (0.05, 0.1), (0.15, 0.3), "box"),
    "wall_clock": KindSpec("clock", (0.25, 0.4), (0.04, 0.06), (0.25, 0.4), "box"),
    "vase": KindSpec("vase", (0.1, 0.2), (0.1, 0.2), (0.2, 0.45), "cylinder"),
    "cup": KindSpec("cup", (0.07, 0.09), (0.07, 0.09), (0.08, 0.12), "cylinder"),
    "bottle": KindSpec("bottle", (0.06, 0.09), (0.06, 0.09), (0.22, 0.32), "bottle"),
    # unlabelled obstacles
    "counter": KindSpec(None, (1.2, 3.2), (0.58, 0.65), (0.88, 0.92), "box", (1.0,)),
    "cabinet": KindSpec(None, (0.8, 1.6), (0.4, 0.6), (0.8, 1.0), "box", (1.0,)),
    "wardrobe": KindSpec(None, (1.0, 2.0), (0.55, 0.65), (1.9, 2.1), "box"),
    "nightstand": KindSpec(None, (0.4, 0.5), (0.35, 0.45), (0.5, 0.6), "box", (1.0,)),
    "dresser": KindSpec(None, (1.0, 1.5), (0.45, 0.55), (0.75, 0.9), "box", (1.0,)),
    "desk": KindSpec(None, (1.1, 1.6), (0.6, 0.75), (0.72, 0.76), "table", (1.0,)),
    "coffee_table": KindSpec(None, (0.9, 1.3), (0.5, 0.7), (0.4, 0.48), "table", (1.0,)),
    "side_table": KindSpec(None, (0.4, 0.55), (0.4, 0.55), (0.5, 0.65), "table", (1.0,)),
    "tv_stand": KindSpec(None, (1.0, 1.6), (0.38, 0.45), (0.45, 0.6), "box", (1.0,)),
    "bathtub": KindSpec(None, (1.5, 1.8), (0.7, 0.8), (0.5, 0.6), "box"),
    "vanity": KindSpec(None, (0.6, 1.0), (0.45, 0.55), (0.78, 0.85), "box", (1.0,)),
    "shelf": KindSpec(None, (0.7, 1.2), (0.28, 0.36), (1.6, 2.0), "shelf", (0.25, 0.5, 0.75, 1.0)),
    # laundry, entry and storage rooms of the Matterport3D-scale world
    "washer": KindSpec(None, (0.6, 0.62), (0.6, 0.65), (0.85, 0.9), "box"),
    "dryer": KindSpec(None, (0.6, 0.62), (0.6, 0.65), (0.85, 0.9), "box"),
    "bench": KindSpec(None, (0.9, 1.3), (0.35, 0.45), (0.45, 0.5), "table", (1.0,)),
    "storage_box": KindSpec(None, (0.4, 0.7), (0.3, 0.5), (0.3, 0.6), "box", (1.0,)),
}


def label_of(kind: str) -> int:
    spec = KINDS[kind]
    return LABEL_OTHER if spec.category is None else semantic_index(spec.category)


def sample_size(kind: str, rng: np.random.Generator) -> tuple[float, float, float]:
    spec = KINDS[kind]
    return tuple(float(rng.uniform(*r)) for r in (spec.length_m, spec.depth_m, spec.height_m))


def footprint_corners(position_m, yaw_deg: float, size_m) -> np.ndarray:
    """(4, 2) world corners of an object's footprint rectangle."""
    half = np.array([[-1, -1], [1, -1], [1, 1], [-1, 1]]) * np.asarray(size_m[:2]) / 2
    return half @ rotation_z(yaw_deg)[:2, :2].T + np.asarray(position_m[:2])


def world_bbox(position_m, yaw_deg: float, size_m) -> tuple[tuple[float, ...], tuple[float, ...]]:
    corners = footprint_corners(position_m, yaw_deg, size_m)
    z0 = float(position_m[2])
    lo = (*corners.min(0).tolist(), z0)
    hi = (*corners.max(0).tolist(), z0 + float(size_m[2]))
    return lo, hi


class _Parts:
    """Adds boxes given in an object's local frame."""

    def __init__(self, builder: MeshBuilder, obj: SceneObject, label: int) -> None:
        self.b, self.obj, self.label = builder, obj, label
        self.rot = rotation_z(obj.yaw_deg)
        self.origin = np.asarray(obj.position_m, dtype=float)

    def box(self, cx, cy, z0, sx, sy, sz) -> None:
        center = self.origin + self.rot @ np.array([cx, cy, z0 + sz / 2])
        self.b.add_box(tuple(center), (sx, sy, sz), self.label, self.obj.object_id, self.obj.yaw_deg)

    def cylinder(self, cx, cy, z0, r, h, top_r=None) -> None:
        base = self.origin + self.rot @ np.array([cx, cy, z0])
        self.b.add_cylinder(tuple(base), r, h, self.label, self.obj.object_id, top_r)


def build(builder: MeshBuilder, obj: SceneObject) -> None:
    """Adds the parts of one object to the mesh builder."""
    spec = KINDS[obj.kind]
    p = _Parts(builder, obj, label_of(obj.kind))
    L, D, H = obj.size_m
    if spec.shape == "box":
        p.box(0, 0, 0, L, D, H)
    elif spec.shape == "table":
        top = 0.04
        p.box(0, 0, H - top, L, D, top)
        leg = 0.05
        for sx in (-1, 1):
            for sy in (-1, 1):
                p.box(sx * (L / 2 - leg), sy * (D / 2 - leg), 0, leg, leg, H - top)
    elif spec.shape == "chair":
        seat_h, leg = 0.45, 0.04
        p.box(0, 0, seat_h - 0.05, L, D, 0.05)
        for sx in (-1, 1):
            for sy in (-1, 1):
                p.box(sx * (L / 2 - leg), sy * (D / 2 - leg), 0, leg, leg, seat_h - 0.05)
        p.box(0, -D / 2 + 0.025, seat_h, L, 0.05, H - seat_h)  # backrest at the rear
    elif spec.shape == "sofa":
        base_h, back_d, arm_w = 0.42, 0.2, 0.15
        p.box(0, 0, 0, L, D, base_h)
        p.box(0, -D / 2 + back_d / 2, base_h, L, back_d, H - base_h)
        for sx in (-1, 1):
            p.box(sx * (L / 2 - arm_w / 2), 0, base_h, arm_w, D, 0.2)
    elif spec.shape == "bed":
        p.box(0, 0.04, 0, L, D - 0.08, 0.5)
        p.box(0, -D / 2 + 0.04, 0, L, 0.08, H)  # headboard at the rear (against the wall)
        p.box(0, -D / 2 + 0.3, 0.5, L * 0.8, 0.35, 0.12)  # pillows
    elif spec.shape == "toilet":
        p.box(0, -D / 2 + 0.1, 0, L, 0.2, H)  # tank against the wall
        p.cylinder(0, 0.1, 0, L / 2, 0.42, L / 2 * 0.9)
    elif spec.shape == "panel":
        p.box(0, 0, 0, L, D, H)
    elif spec.shape == "plant":
        r_pot = min(L, D) / 2 * 0.6
        pot_h = min(0.35, H * 0.35)
        p.cylinder(0, 0, 0, r_pot * 0.8, pot_h, r_pot)
        p.cylinder(0, 0, pot_h, min(L, D) / 2, H - pot_h, min(L, D) / 2 * 0.4)
    elif spec.shape == "cylinder":
        p.cylinder(0, 0, 0, L / 2, H)
    elif spec.shape == "bottle":
        p.cylinder(0, 0, 0, L / 2, H * 0.65)
        p.cylinder(0, 0, H * 0.65, L / 5, H * 0.35)
    elif spec.shape == "shelf":
        t = 0.03
        p.box(0, -D / 2 + t / 2, 0, L, t, H)  # back panel
        for sx in (-1, 1):
            p.box(sx * (L / 2 - t / 2), 0, 0, t, D, H)
        for f in (0.0, *spec.surfaces):
            z = min(f * H, H - t)
            p.box(0, 0, z, L, D, t)
    else:  # pragma: no cover - KINDS and this function are edited together
        raise ValueError(f"unknown shape {spec.shape!r} for kind {obj.kind!r}")


def surface_heights_m(obj: SceneObject) -> list[float]:
    """World z of the surfaces small objects can stand on (the tops of boards and tables)."""
    H = obj.size_m[2]
    if KINDS[obj.kind].shape == "shelf":
        board = 0.03  # boards as built above: from min(f*H, H - t) up by t
        return [obj.position_m[2] + min(f * H, H - board) + board for f in KINDS[obj.kind].surfaces]
    return [obj.position_m[2] + f * H for f in KINDS[obj.kind].surfaces]

"""The `Scene`: one floor of a house as a labelled triangle mesh plus its description.

Procedural houses and imported scans both end as a Scene, and everything downstream (the
top-down ground truth, later the simulator) reads only this type. Frame: metres, z up,
the floor at z = 0 (importers shift each floor there). Every face carries a label (an
index into `categories.LABEL_NAMES`) and an object id (an index into `objects`, or -1 for
structure: floor, walls, ceiling).
"""

from __future__ import annotations

from dataclasses import dataclass, field

import numpy as np
import trimesh

from datagen.world.categories import LABEL_NAMES, NUM_LABELS, SEMANTIC_CATEGORIES


@dataclass(frozen=True)
class Room:
    """A room's floor area as a polygon (counter-clockwise (N, 2) vertices, metres)."""

    room_id: int
    room_type: str
    polygon_xy_m: np.ndarray

    @property
    def area_m2(self) -> float:
        x, y = self.polygon_xy_m[:, 0], self.polygon_xy_m[:, 1]
        return float(0.5 * abs(np.dot(x, np.roll(y, -1)) - np.dot(y, np.roll(x, -1))))

    def contains(self, xy_m: np.ndarray) -> np.ndarray:
        """Which of the (N, 2) points lie inside the polygon (even-odd rule)."""
        pts = np.atleast_2d(np.asarray(xy_m, dtype=float))
        poly = self.polygon_xy_m
        inside = np.zeros(len(pts), dtype=bool)
        for (x0, y0), (x1, y1) in zip(poly, np.roll(poly, -1, axis=0)):
            crosses = (y0 > pts[:, 1]) != (y1 > pts[:, 1])
            with np.errstate(divide="ignore", invalid="ignore"):
                x_at = x0 + (pts[:, 1] - y0) * (x1 - x0) / (y1 - y0)
            inside ^= crosses & (pts[:, 0] < x_at)
        return inside


@dataclass(frozen=True)
class Door:
    """An opening between two rooms: a door (0.8-1.2 m, with a lintel) or an open passage.

    `polygon_xy_m` is the opening's footprint through the wall thickness; `room_ids` are
    the rooms on either side (-1 where unknown, as in scans).
    """

    door_id: int
    kind: str  # "door" or "passage"
    room_ids: tuple[int, int]
    center_xy_m: tuple[float, float]
    width_m: float
    polygon_xy_m: np.ndarray


@dataclass(frozen=True)
class SceneObject:
    """One object instance: a semantic category (or None for an unlabelled obstacle).

    `kind` is the finer furniture type ("nightstand", "counter", "dining_table", ...).
    `bbox_min_m` / `bbox_max_m` are the world-axis bounding box of its geometry;
    `support_id` is the object it stands on (None: the floor or a wall).
    """

    object_id: int
    kind: str
    category: str | None
    room_id: int
    position_m: tuple[float, float, float]  # base centre (x, y, z of its bottom)
    yaw_deg: float
    size_m: tuple[float, float, float]  # extent in its own frame (length, depth, height)
    bbox_min_m: tuple[float, float, float]
    bbox_max_m: tuple[float, float, float]
    support_id: int | None = None


@dataclass
class Scene:
    """A labelled mesh of one floor and its structured description."""

    name: str
    mesh: trimesh.Trimesh
    face_labels: np.ndarray  # (F,) int16, index into LABEL_NAMES
    face_objects: np.ndarray  # (F,) int32, index into objects or -1
    rooms: list[Room] = field(default_factory=list)
    doors: list[Door] = field(default_factory=list)
    objects: list[SceneObject] = field(default_factory=list)
    source: str = "procedural"
    meta: dict = field(default_factory=dict)

    def __post_init__(self) -> None:
        n_faces = len(self.mesh.faces)
        self.face_labels = np.asarray(self.face_labels, dtype=np.int16)
        self.face_objects = np.asarray(self.face_objects, dtype=np.int32)
        if self.face_labels.shape != (n_faces,):
            raise ValueError(
                f"scene {self.name!r}: face_labels has shape {self.face_labels.shape}, "
                f"the mesh has {n_faces} faces"
            )
        if self.face_objects.shape != (n_faces,):
            raise ValueError(
                f"scene {self.name!r}: face_objects has shape {self.face_objects.shape}, "
                f"the mesh has {n_faces} faces"
            )
        if n_faces and (self.face_labels.min() < 0 or self.face_labels.max() >= NUM_LABELS):
            raise ValueError(
                f"scene {self.name!r}: face label out of range 0..{NUM_LABELS - 1} "
                f"(min {self.face_labels.min()}, max {self.face_labels.max()})"
            )
        for i, obj in enumerate(self.objects):
            if obj.object_id != i:
                raise ValueError(f"scene {self.name!r}: objects[{i}] has object_id {obj.object_id}")
            if obj.category is not None and obj.category not in SEMANTIC_CATEGORIES:
                raise ValueError(f"scene {self.name!r}: object {i} has unknown category {obj.category!r}")
            if obj.support_id is not None and not 0 <= obj.support_id < len(self.objects):
                raise ValueError(f"scene {self.name!r}: object {i} has support_id {obj.support_id}")
        if n_faces and (self.face_objects.min() < -1 or self.face_objects.max() >= len(self.objects)):
            raise ValueError(
                f"scene {self.name!r}: face_objects must be -1 or an index below {len(self.objects)}"
            )

    @property
    def bounds_m(self) -> np.ndarray:
        """(2, 3) axis-aligned bounds of the mesh."""
        return np.asarray(self.mesh.bounds, dtype=float)

    def categories_present(self) -> set[str]:
        """Semantic categories with at least one face in the mesh."""
        labels = np.unique(self.face_labels)
        return {LABEL_NAMES[i] for i in labels if i < len(SEMANTIC_CATEGORIES)}

    def objects_of(self, category: str) -> list[SceneObject]:
        return [o for o in self.objects if o.category == category]

    def supported_by(self, object_id: int) -> list[SceneObject]:
        return [o for o in self.objects if o.support_id == object_id]

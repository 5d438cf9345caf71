"""Mesh building blocks: boxes and cylinders with a label and an object id per face.

`MeshBuilder` collects parts in numpy and makes one `trimesh.Trimesh` at the end, which is
much faster than concatenating thousands of small trimesh objects.
"""

from __future__ import annotations

import numpy as np
import trimesh

# Unit cube [-0.5, 0.5]^3: 8 corners, 12 outward-facing triangles.
_CUBE_VERTS = np.array(
    [[x, y, z] for x in (-0.5, 0.5) for y in (-0.5, 0.5) for z in (-0.5, 0.5)], dtype=float
)
_CUBE_FACES = np.array(
    [
        [0, 1, 3], [0, 3, 2],  # x = -0.5
        [4, 6, 7], [4, 7, 5],  # x = +0.5
        [0, 4, 5], [0, 5, 1],  # y = -0.5
        [2, 3, 7], [2, 7, 6],  # y = +0.5
        [0, 2, 6], [0, 6, 4],  # z = -0.5
        [1, 5, 7], [1, 7, 3],  # z = +0.5
    ],
    dtype=np.int64,
)


def rotation_z(yaw_deg: float) -> np.ndarray:
    """3x3 rotation about +z by yaw_deg (counter-clockwise seen from above)."""
    a = np.deg2rad(yaw_deg)
    c, s = np.cos(a), np.sin(a)
    return np.array([[c, -s, 0.0], [s, c, 0.0], [0.0, 0.0, 1.0]])


def _cylinder_template(sections: int) -> tuple[np.ndarray, np.ndarray]:
    mesh = trimesh.creation.cylinder(radius=1.0, height=1.0, sections=sections)
    return np.asarray(mesh.vertices), np.asarray(mesh.faces, dtype=np.int64)


class MeshBuilder:
    """Accumulates labelled parts; `build()` returns (mesh, face_labels, face_objects)."""

    def __init__(self) -> None:
        self._verts: list[np.ndarray] = []
        self._faces: list[np.ndarray] = []
        self._labels: list[np.ndarray] = []
        self._objects: list[np.ndarray] = []
        self._n_verts = 0
        self._cyl = _cylinder_template(12)

    def add(self, verts: np.ndarray, faces: np.ndarray, label: int, object_id: int = -1) -> None:
        """Add raw geometry (world frame) with one label and object id for all its faces."""
        self._verts.append(np.asarray(verts, dtype=float))
        self._faces.append(np.asarray(faces, dtype=np.int64) + self._n_verts)
        self._labels.append(np.full(len(faces), label, dtype=np.int16))
        self._objects.append(np.full(len(faces), object_id, dtype=np.int32))
        self._n_verts += len(verts)

    def add_box(
        self,
        center_m: tuple[float, float, float],
        size_m: tuple[float, float, float],
        label: int,
        object_id: int = -1,
        yaw_deg: float = 0.0,
    ) -> None:
        """An oriented box: centre, (length along local x, depth along local y, height), yaw."""
        verts = (_CUBE_VERTS * np.asarray(size_m, dtype=float)) @ rotation_z(yaw_deg).T
        self.add(verts + np.asarray(center_m, dtype=float), _CUBE_FACES, label, object_id)

    def add_cylinder(
        self,
        base_center_m: tuple[float, float, float],
        radius_m: float,
        height_m: float,
        label: int,
        object_id: int = -1,
        top_radius_m: float | None = None,
    ) -> None:
        """A vertical (optionally tapered) 12-sided cylinder standing on base_center_m."""
        verts, faces = self._cyl
        v = verts.copy()
        z01 = v[:, 2] + 0.5  # 0 at the bottom, 1 at the top
        top = radius_m if top_radius_m is None else top_radius_m
        scale = radius_m + (top - radius_m) * z01
        v[:, 0] *= scale
        v[:, 1] *= scale
        v[:, 2] = z01 * height_m
        self.add(v + np.asarray(base_center_m, dtype=float), faces, label, object_id)

    def build(self) -> tuple[trimesh.Trimesh, np.ndarray, np.ndarray]:
        if not self._faces:
            raise ValueError("MeshBuilder.build: no geometry was added")
        mesh = trimesh.Trimesh(
            vertices=np.concatenate(self._verts),
            faces=np.concatenate(self._faces),
            process=False,  # keep face order: labels are per face
        )
        return mesh, np.concatenate(self._labels), np.concatenate(self._objects)

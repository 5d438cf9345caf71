"""First-hit ray casting on a triangle mesh with Embree (embreex), the engine trimesh uses.

trimesh's `RayMeshIntersector.intersects_id` spends most of its time recomputing hit
locations that the ray parameter already gives, so the embreex scene is called directly
(several times faster per frame). Coordinates are shifted to the mesh's
lower corner before the float32 conversion Embree needs, for precision.
"""

from __future__ import annotations

import numpy as np
import trimesh
from embreex import rtcore_scene
from embreex.mesh_construction import TriangleMesh


class RayCaster:
    def __init__(self, mesh: trimesh.Trimesh):
        self.origin = np.asarray(mesh.vertices, dtype=np.float64).min(axis=0)
        self._scene = rtcore_scene.EmbreeScene()
        TriangleMesh(
            scene=self._scene,
            vertices=(np.asarray(mesh.vertices, dtype=np.float64) - self.origin).astype(np.float32),
            indices=np.asarray(mesh.faces, dtype=np.int32),
        )

    def cast(self, origins: np.ndarray, directions: np.ndarray) -> tuple[np.ndarray, np.ndarray]:
        """(face index or -1, ray parameter t or inf) of the first hit of every ray; the hit
        point is origin + t * direction (directions need not be unit length)."""
        o = (np.asarray(origins, dtype=np.float64) - self.origin).astype(np.float32)
        d = np.ascontiguousarray(directions, dtype=np.float32)
        res = self._scene.run(np.ascontiguousarray(np.broadcast_to(o, d.shape)), d, output=1)
        face = res["primID"].astype(np.int64)
        t = res["tfar"].astype(np.float64)
        miss = face < 0
        t[miss] = np.inf
        return face, t

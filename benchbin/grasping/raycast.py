"""First-hit ray casting against one mesh with Embree (``embreex``); the scene is built once."""

from __future__ import annotations

import numpy as np
import trimesh


class Raycaster:
    def __init__(self, mesh: trimesh.Trimesh):
        from embreex.mesh_construction import TriangleMesh

        from ..embree import new_scene

        self.mesh = mesh
        self.face_normals = np.asarray(mesh.face_normals, dtype=float)
        self._scene = new_scene()
        TriangleMesh(
            self._scene,
            np.ascontiguousarray(mesh.vertices, dtype=np.float32),
            np.ascontiguousarray(mesh.faces, dtype=np.int32),
        )

    def first_hits(self, origins: np.ndarray, directions: np.ndarray) -> tuple[np.ndarray, np.ndarray]:
        """Distance along each (unit) direction to the first hit (inf if none) and the triangle index (-1)."""
        shape = origins.shape[:-1]
        o = np.ascontiguousarray(origins.reshape(-1, 3), dtype=np.float32)
        d = np.ascontiguousarray(directions.reshape(-1, 3), dtype=np.float32)
        if len(o) == 0:
            return np.zeros(shape), np.zeros(shape, dtype=np.int64)
        res = self._scene.run(o, d, output=1)
        tri = res["primID"].astype(np.int64)
        hit = res["geomID"] >= 0
        t = np.where(hit, res["tfar"].astype(float), np.inf)
        tri = np.where(hit, tri, -1)
        return t.reshape(shape), tri.reshape(shape)

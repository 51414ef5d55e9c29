"""Collision shapes built from arrays: the one place that turns a triangle mesh into a coal BVH."""

from __future__ import annotations

import coal
import numpy as np


def coal_mesh(vertices: np.ndarray, faces: np.ndarray) -> coal.BVHModelOBBRSS:
    """A coal BVH of the triangle mesh ``vertices (V, 3)`` m, ``faces (F, 3)``, in the mesh's own frame."""
    bvh = coal.BVHModelOBBRSS()
    bvh.beginModel(len(faces), len(vertices))
    bvh.addVertices(np.ascontiguousarray(vertices, dtype=float))
    bvh.addTriangles(np.ascontiguousarray(faces, dtype=np.int64))
    bvh.endModel()
    return bvh

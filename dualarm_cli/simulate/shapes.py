"""Small MjSpec helpers shared by the robot's and the world's models: orientations and convex-piece meshes."""

from __future__ import annotations

import numpy as np
from scipy.spatial.transform import Rotation


def quat_wxyz(R: np.ndarray) -> np.ndarray:
    """MuJoCo's quaternion (w, x, y, z) of a rotation matrix (3, 3)."""
    x, y, z, w = Rotation.from_matrix(np.asarray(R, float)).as_quat()
    return np.array([w, x, y, z])


def add_pieces(spec, body, name: str, pieces: list[np.ndarray], T_body_mesh: np.ndarray, **geom) -> list[str]:
    """One mesh geom per convex piece (vertices (V, 3) in the mesh's frame, placed at ``T_body_mesh`` in the body);
    MuJoCo takes each piece's convex hull. Returns the geoms' names (``NAME#i``)."""
    import mujoco

    names = []
    for i, vertices in enumerate(pieces):
        mesh_name = f"mesh:{name}#{i}"
        points = np.asarray(vertices, float) @ T_body_mesh[:3, :3].T + T_body_mesh[:3, 3]
        spec.add_mesh(name=mesh_name, uservert=points.ravel())
        body.add_geom(name=f"{name}#{i}", type=mujoco.mjtGeom.mjGEOM_MESH, meshname=mesh_name, **geom)
        names.append(f"{name}#{i}")
    return names

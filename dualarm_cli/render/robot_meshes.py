"""A robot rebuilt from its URDF alone, its geometry as triangle meshes posed by a configuration."""

from __future__ import annotations

from pathlib import Path
from typing import Mapping, Sequence

import numpy as np
import pinocchio as pin
import trimesh

from ..errors import InputError
from ..robot.model import read_urdf
from .records import RGB, PlacedMesh

ROBOT_RGB: RGB = (0.47, 0.55, 0.68)   # collision geometry (URDF collision colours are placeholders)
_MIN_VISUAL_ALPHA = 0.5               # translucent visual geometry (often collision spheres) is left out
_CYLINDER_SECTIONS = 24


class RobotMeshes:
    """A pinocchio model of ``urdf`` (read by the robot layer's :func:`~dualarm_cli.robot.model.read_urdf`: a plan
    names its URDF and package folders, not a robot description) and the triangle mesh of each of its geometries.

    ``geometry`` is "collision" (boxes, cylinders and meshes: fast) or "visual" (the
    URDF's visual meshes, e.g. Baxter's DAE files, loaded by pinocchio; ~2 s). Meshes are
    in their geometry's frame, metres.
    """

    def __init__(self, urdf: Path, package_dirs: tuple[Path, ...], geometry: str, what: str = "robot"):
        self.model, self.geometry_model = read_urdf(urdf, package_dirs, geometry, what)
        self.data = self.model.createData()
        self.geometry_data = self.geometry_model.createData()
        self.meshes: list[tuple[int, str, np.ndarray, np.ndarray, RGB]] = []
        for index, obj in enumerate(self.geometry_model.geometryObjects):
            mesh = _triangles(obj.geometry)
            if mesh is None or (geometry == "visual" and obj.meshColor[3] < _MIN_VISUAL_ALPHA):
                continue
            rgb = ROBOT_RGB if geometry == "collision" else tuple(float(c) for c in obj.meshColor[:3])
            self.meshes.append((index, obj.name, mesh[0], mesh[1], rgb))

    def configuration(self, q_by_name: Mapping[str, float], what: str) -> np.ndarray:
        """The configuration vector (nq,) of joint values by name (rad or m); every moving joint must be named."""
        return self.configurations(tuple(q_by_name), np.array([list(q_by_name.values())], dtype=float), what)[0]

    def configurations(self, joint_names: Sequence[str], rows: np.ndarray, what: str) -> np.ndarray:
        """Configuration vectors (K, nq) of ``rows`` (K, J) of values of ``joint_names`` (J,);
        every moving joint must be named once."""
        moving = [j for j in range(1, self.model.njoints) if self.model.nqs[j] > 0]
        unknown = sorted(set(joint_names) - {self.model.names[j] for j in moving})
        missing = [self.model.names[j] for j in moving if self.model.names[j] not in joint_names]
        if unknown or missing:
            raise InputError(f"{what}: q must give every moving joint of the URDF by name; "
                             + (f"unknown: {', '.join(unknown)}; " if unknown else "")
                             + (f"missing: {', '.join(missing)}" if missing else ""))
        column = {name: k for k, name in enumerate(joint_names)}
        rows = np.asarray(rows, dtype=float)
        q = np.tile(pin.neutral(self.model), (len(rows), 1))
        for j in moving:
            value, start = rows[:, column[self.model.names[j]]], self.model.idx_qs[j]
            if self.model.nqs[j] == 1:
                q[:, start] = value
            else:  # a continuous joint is (cos, sin)
                q[:, start], q[:, start + 1] = np.cos(value), np.sin(value)
        return q

    def placements(self, q: np.ndarray) -> np.ndarray:
        """The world poses (M, 4, 4) of the meshes (in the order of ``meshes``) at configuration ``q`` (nq,)."""
        pin.forwardKinematics(self.model, self.data, q)
        pin.updateGeometryPlacements(self.model, self.data, self.geometry_model, self.geometry_data)
        return np.array([self.geometry_data.oMg[index].homogeneous for index, *_ in self.meshes]).reshape(-1, 4, 4)

    def frame_pose(self, q: np.ndarray, frame: str, what: str) -> np.ndarray:
        """The world pose (4, 4) of the URDF frame (link) ``frame`` at configuration ``q`` (nq,)."""
        if not self.model.existFrame(frame):
            raise InputError(f"{what}: the URDF has no frame {frame!r}")
        frame_id = self.model.getFrameId(frame)
        pin.forwardKinematics(self.model, self.data, q)
        return pin.updateFramePlacement(self.model, self.data, frame_id).homogeneous.copy()

    def parts(self, q: np.ndarray, prefix: str = "robot") -> tuple[PlacedMesh, ...]:
        """The robot's meshes placed at configuration ``q`` (nq,), by pinocchio forward kinematics."""
        return tuple(PlacedMesh(f"{prefix}/{name}", f"{prefix}/{name}", vertices, faces, T_world_part, rgb, "robot")
                     for (_, name, vertices, faces, rgb), T_world_part in zip(self.meshes, self.placements(q)))


def _triangles(geometry) -> tuple[np.ndarray, np.ndarray] | None:
    """Vertices (V, 3) and faces (F, 3) of a coal geometry in its own frame; None for an unknown kind."""
    kind = type(geometry).__name__
    if kind == "Box":
        mesh = trimesh.creation.box(extents=2.0 * np.asarray(geometry.halfSide))
    elif kind == "Cylinder":
        mesh = trimesh.creation.cylinder(radius=geometry.radius, height=2.0 * geometry.halfLength,
                                         sections=_CYLINDER_SECTIONS)
    elif kind == "Sphere":
        mesh = trimesh.creation.icosphere(subdivisions=2, radius=geometry.radius)
    elif kind == "Capsule":
        mesh = trimesh.creation.capsule(height=2.0 * geometry.halfLength, radius=geometry.radius,
                                        count=[_CYLINDER_SECTIONS, _CYLINDER_SECTIONS // 2])
    elif kind == "Cone":  # trimesh's cone has its base at z = 0, coal's is centred
        mesh = trimesh.creation.cone(radius=geometry.radius, height=2.0 * geometry.halfLength,
                                     sections=_CYLINDER_SECTIONS)
        mesh.apply_translation([0.0, 0.0, -geometry.halfLength])
    elif kind.startswith("BVHModel"):
        faces = np.array([[t[0], t[1], t[2]] for t in map(geometry.tri_indices, range(geometry.num_tris))],
                         dtype=np.int64).reshape(-1, 3)
        return np.asarray(geometry.vertices(), dtype=float), faces
    elif kind.startswith("Convex"):
        mesh = trimesh.convex.convex_hull(np.asarray(geometry.points(), dtype=float))
    else:
        return None
    return np.asarray(mesh.vertices, dtype=float), np.asarray(mesh.faces, dtype=np.int64)

"""The 3-D scene of ``dualarm view`` on a viser server: the robot from its URDF (collision and visual geometry, one
shown at a time), the fixtures and the part, posed by the caller.

Meshes come from the render layer (:class:`~dualarm_cli.render.robot_meshes.RobotMeshes`, the same triangles as the
PNG and GLB of ``dualarm show``); each is a viser node ``/robot/<geometry>/<name>`` placed at its world pose.
"""

from __future__ import annotations

from typing import Sequence

import numpy as np
import viser
import viser.transforms as vtf

from ..render.records import RGB, PlacedMesh
from ..render.robot_meshes import RobotMeshes

GEOMETRIES = ("collision", "visual")
ARM_RGB = {"right": (0.90, 0.45, 0.45), "left": (0.45, 0.55, 0.95)}   # the links of an arm that moves


def rgb255(rgb: RGB) -> tuple[int, int, int]:
    """An RGB triple in [0, 1] as 0-255 integers (viser's colour)."""
    return tuple(int(round(255 * min(max(float(c), 0.0), 1.0))) for c in rgb)


def wxyz(T: np.ndarray) -> np.ndarray:
    """The rotation of a pose (4, 4) as a unit quaternion (w, x, y, z), viser's order."""
    return vtf.SO3.from_matrix(np.asarray(T)[:3, :3]).wxyz


def place(handle, T_world_node: np.ndarray) -> None:
    """Move a viser node to the pose ``T_world_node`` (4, 4)."""
    handle.position = np.asarray(T_world_node)[:3, 3]
    handle.wxyz = wxyz(T_world_node)


def add_part(server: viser.ViserServer, name: str, part: PlacedMesh, opacity: float | None = None):
    """A :class:`PlacedMesh` as a viser mesh node ``name`` at its pose."""
    return server.scene.add_mesh_simple(name, np.asarray(part.vertices, np.float32), np.asarray(part.faces, np.uint32),
                                        color=rgb255(part.rgb), opacity=opacity, position=part.T_world_part[:3, 3],
                                        wxyz=wxyz(part.T_world_part))


class RobotNodes:
    """The robot's meshes of every geometry in ``robots`` (geometry -> :class:`RobotMeshes` of the same URDF) under
    ``/robot/<geometry>``; :meth:`show` picks the geometry drawn, :meth:`pose` moves the drawn one."""

    def __init__(self, server: viser.ViserServer, robots: dict[str, RobotMeshes], shown: str):
        self.server, self.robots = server, robots
        self.roots = {g: server.scene.add_frame(f"/robot/{g}", show_axes=False) for g in robots}
        self.nodes = {g: [server.scene.add_mesh_simple(f"/robot/{g}/{name.replace('/', '_')}",
                                                       np.asarray(v, np.float32), np.asarray(f, np.uint32),
                                                       color=rgb255(rgb))
                          for _, name, v, f, rgb in robot.meshes]
                      for g, robot in robots.items()}
        self.shown = shown
        self.q: np.ndarray | None = None
        self.tinted: frozenset[str] = frozenset()
        for g, root in self.roots.items():
            root.visible = g == shown

    @property
    def model(self) -> RobotMeshes:
        """The robot of the geometry shown (every geometry has the same joints and frames)."""
        return self.robots[self.shown]

    def show(self, geometry: str) -> None:
        """Draw ``geometry`` ("collision" or "visual") and hide the other, at the last configuration posed."""
        self.shown = geometry
        for g, root in self.roots.items():
            root.visible = g == geometry
        if self.q is not None:
            self.pose(self.q)

    def tint(self, first_joints: dict[str, str], sides: Sequence[str]) -> None:
        """Draw the links of the arms in ``sides`` (each arm: the subtree of its first joint, ``first_joints[side]``)
        in their side's colour ``ARM_RGB``, the other links in their own."""
        sides = frozenset(sides)
        if sides == self.tinted:
            return
        self.tinted = sides
        for g, robot in self.robots.items():
            model = robot.model
            below = {s: set(model.subtrees[model.getJointId(first_joints[s])]) for s in sides}
            for handle, (index, _, _, _, rgb) in zip(self.nodes[g], robot.meshes):
                joint = robot.geometry_model.geometryObjects[index].parentJoint
                side = next((s for s in sides if joint in below[s]), None)
                handle.color = rgb255(rgb if side is None else ARM_RGB[side])

    def pose(self, q: np.ndarray) -> None:
        """Place the drawn geometry at configuration ``q`` (nq,) (pinocchio forward kinematics)."""
        self.q = np.asarray(q, dtype=float)
        with self.server.atomic():
            for handle, T_world_mesh in zip(self.nodes[self.shown], self.model.placements(self.q)):
                place(handle, T_world_mesh)


def add_fixtures(server: viser.ViserServer, fixtures: Sequence[PlacedMesh]) -> list:
    """The fixtures as still nodes ``/fixtures/<name>``."""
    return [add_part(server, f"/fixtures/{part.name}", part) for part in fixtures]

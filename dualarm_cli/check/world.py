"""The validator's collision world: the robot's shapes, the fixtures and the object, in python-fcl.

The broad phase is a screen of axis-aligned world boxes around every body (:meth:`World.boxes`, in numpy for all
pairs at once): two bodies whose boxes are apart cannot touch. Each pair whose boxes touch or overlap is decided
by ``fcl.collide``, its robot shapes moved to their poses only then; touching counts as a collision. The boxes
are the ones the clearance screens its distance queries with, computed once per configuration.
"""

from __future__ import annotations

from dataclasses import dataclass

import fcl
import numpy as np
import trimesh

from .robot import CheckRobot, fcl_mesh, fcl_transform

_REQUEST = fcl.CollisionRequest()


@dataclass(frozen=True)
class Body:
    """A named triangle mesh: ``mesh`` a trimesh in its own frame (the object) or in the world (a fixture)."""

    name: str
    mesh: trimesh.Trimesh


_TOUCH = 1e-9          # m: boxes this near count as touching (rounding must not hide a contact from the screen)


def _overlap(centre_a: np.ndarray, half_a: np.ndarray, centre_b: np.ndarray, half_b: np.ndarray) -> np.ndarray:
    """The flat indices of the pairs of boxes (the (..., 3) arrays broadcast) that touch or overlap."""
    return np.flatnonzero(np.all(np.abs(centre_a - centre_b) <= half_a + half_b + _TOUCH, axis=-1))


def collide(a, b) -> bool:
    """Whether two fcl objects touch or overlap (``CollisionResult.is_collision``; the return value counts contacts)."""
    result = fcl.CollisionResult()
    fcl.collide(a, b, _REQUEST, result)
    return bool(result.is_collision)


class World:
    """The robot, the fixtures (``Body`` in world coordinates) and optionally the object (``Body``, object frame)."""

    def __init__(self, robot: CheckRobot, fixtures: list[Body], obj: Body | None):
        self.robot = robot
        self.fixtures = fixtures
        self.fixture_geometries = [fcl_mesh(f.mesh.vertices, f.mesh.faces) for f in fixtures]
        self.fixture_objects = [fcl.CollisionObject(g) for g in self.fixture_geometries]
        self.object = obj
        self.fixture_box = np.array([[(f.mesh.bounds[0] + f.mesh.bounds[1]) / 2, (f.mesh.bounds[1] - f.mesh.bounds[0]) / 2]
                                     for f in fixtures]).reshape(-1, 2, 3)
        if obj is not None:
            self.object_geometry = fcl_mesh(obj.mesh.vertices, obj.mesh.faces)
            self.object_fcl = fcl.CollisionObject(self.object_geometry)
            self.object_box = np.array([(obj.mesh.bounds[0] + obj.mesh.bounds[1]) / 2,
                                        (obj.mesh.bounds[1] - obj.mesh.bounds[0]) / 2])
            self.T_world_object = np.eye(4)

    def set_configuration(self, q: np.ndarray) -> None:
        """Pose the robot's shapes at configuration ``q`` (nq,) (their fcl objects move when a query needs them)."""
        self.robot.frames(q)
        self.robot.shape_poses()

    def self_collisions(self) -> list[tuple[int, int]]:
        """Pairs of robot shapes (indices, i < j) in contact that the pair list checks."""
        robot = self.robot
        centre, half = robot.box_world
        a, b = robot.pair_a, robot.pair_b
        near = _overlap(centre[a], half[a], centre[b], half[b])
        return [(int(a[k]), int(b[k])) for k in near if collide(robot.place_shape(a[k]), robot.place_shape(b[k]))]

    def _robot_hits(self, other, centre: np.ndarray, half: np.ndarray) -> set[int]:
        """Robot shapes touching the fcl object ``other`` whose world box has ``centre`` and ``half`` sizes (3,)."""
        robot = self.robot
        near = _overlap(*robot.box_world, centre[None], half[None])
        return {int(i) for i in near if collide(robot.place_shape(i), other)}

    def robot_fixture_collisions(self) -> list[tuple[int, int]]:
        """(robot shape, fixture) index pairs in contact."""
        robot = self.robot
        centre, half = robot.box_world
        near = _overlap(centre[:, None], half[:, None], self.fixture_box[None, :, 0], self.fixture_box[None, :, 1])
        pairs = [divmod(int(k), len(self.fixtures)) for k in near]
        return sorted((i, f) for i, f in pairs if collide(robot.place_shape(i), self.fixture_objects[f]))

    def place_object(self, T_world_object: np.ndarray) -> None:
        self.T_world_object = T_world_object
        self.object_fcl.setTransform(fcl_transform(T_world_object))

    @property
    def bodies(self) -> list:
        """The fcl objects of the clearance queries, indexed as bodies: the robot's shapes, the fixtures, the object."""
        return self.robot.objects + self.fixture_objects + ([self.object_fcl] if self.object is not None else [])

    def body_names(self) -> list[str]:
        return [s.name for s in self.robot.shapes] + [f.name for f in self.fixtures] + (
            ["object"] if self.object is not None else [])

    def boxes(self) -> tuple[np.ndarray, np.ndarray]:
        """Centres and half sizes (B, 3) of axis-aligned world boxes around every body, as placed now: the robot's
        shapes' (:attr:`CheckRobot.box_world`), the fixtures', the object's."""
        robot = self.robot
        centres, halves = [robot.box_world[0], self.fixture_box[:, 0]], [robot.box_world[1], self.fixture_box[:, 1]]
        if self.object is not None:
            centre, half = self._object_box()
            centres.append(centre[None])
            halves.append(half[None])
        return np.vstack(centres), np.vstack(halves)

    def _object_box(self) -> tuple[np.ndarray, np.ndarray]:
        T = self.T_world_object
        return T[:3, :3] @ self.object_box[0] + T[:3, 3], np.abs(T[:3, :3]) @ self.object_box[1]

    def object_robot_collisions(self) -> set[int]:
        """Robot shapes in contact with the object (after :meth:`place_object`)."""
        return self._robot_hits(self.object_fcl, *self._object_box())

    def object_fixture_collisions(self) -> set[int]:
        """Fixtures in contact with the object (after :meth:`place_object`)."""
        centre, half = self._object_box()
        near = _overlap(self.fixture_box[:, 0], self.fixture_box[:, 1], centre[None], half[None])
        return {int(k) for k in near if collide(self.object_fcl, self.fixture_objects[k])}

    def object_fixture_distance(self, k: int) -> float:
        """The distance (m) from the placed object to fixture ``k``; 0 when they touch or overlap."""
        return float(fcl.distance(self.object_fcl, self.fixture_objects[k], fcl.DistanceRequest(), fcl.DistanceResult()))

    def object_robot_distance(self) -> float:
        """The smallest distance (m) from the placed object to any robot shape (0 when touching)."""
        return min(float(fcl.distance(self.object_fcl, self.robot.place_shape(i), fcl.DistanceRequest(),
                                      fcl.DistanceResult())) for i in range(len(self.robot.objects)))

    def shape_names(self, indices) -> list[str]:
        return [self.robot.shapes[i].name for i in indices]

"""The validator's collision world: the robot's shapes, the fixtures and the object, in python-fcl.

Queries go through python-fcl's dynamic AABB tree broad phase
(``fcl.DynamicAABBTreeCollisionManager``): the robot's shapes in one manager, refitted per
configuration and queried for its own pairs, against each fixture and against the object; the
object against the few fixtures directly. Each pair the broad phase proposes is decided by
``fcl.collide``; touching counts as a collision.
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
        """Place the robot's shapes at configuration ``q`` (nq,)."""
        self.robot.frames(q)
        self.robot.place_shapes()

    def _shapes_at(self, obj) -> tuple[int, ...]:
        return self.robot.at_translation.get(obj.getTranslation().tobytes(), ())

    def self_collisions(self) -> list[tuple[int, int]]:
        """Pairs of robot shapes (indices, i < j) in contact that the pair list checks.

        The broad phase proposes pairs of fcl objects; each is known by its translation
        (:meth:`CheckRobot.place_shapes`), so a pair off the list is skipped before the narrow phase.
        """
        robot, pairs = self.robot, set()

        def callback(o1, o2, _):
            for i in self._shapes_at(o1):
                for j in self._shapes_at(o2):
                    pair = (min(i, j), max(i, j))
                    if pair in robot.self_pairs and pair not in pairs and collide(robot.objects[i], robot.objects[j]):
                        pairs.add(pair)
            return False

        robot.manager.collide(None, callback)
        return sorted(pairs)

    def _robot_hits(self, other) -> set[int]:
        """Robot shapes touching the fcl object ``other``, through the robot's broad phase."""
        hits: set[int] = set()

        def callback(o1, o2, _):
            for i in self._shapes_at(o1) + self._shapes_at(o2):
                if i not in hits and collide(self.robot.objects[i], other):
                    hits.add(i)
            return False

        self.robot.manager.collide(other, None, callback)
        return hits

    def robot_fixture_collisions(self) -> list[tuple[int, int]]:
        """(robot shape, fixture) index pairs in contact."""
        return sorted((i, k) for k, fx in enumerate(self.fixture_objects) for i in self._robot_hits(fx))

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
        """Centres and half sizes (B, 3) of axis-aligned world boxes around every body, as placed now: each robot
        shape's box in its own frame turned into the world (``|R| @ half``), the fixtures', the object's."""
        robot = self.robot
        R = robot.T_world_shape[:, :3, :3]
        centres = [np.einsum("nij,nj->ni", R, robot.box_center) + robot.T_world_shape[:, :3, 3], self.fixture_box[:, 0]]
        halves = [np.einsum("nij,nj->ni", np.abs(R), robot.box_half), self.fixture_box[:, 1]]
        if self.object is not None:
            T = self.T_world_object
            centres.append((T[:3, :3] @ self.object_box[0] + T[:3, 3])[None])
            halves.append((np.abs(T[:3, :3]) @ self.object_box[1])[None])
        return np.vstack(centres), np.vstack(halves)

    def object_robot_collisions(self) -> set[int]:
        """Robot shapes in contact with the object (after :meth:`place_object`)."""
        return self._robot_hits(self.object_fcl)

    def object_fixture_collisions(self) -> set[int]:
        """Fixtures in contact with the object (after :meth:`place_object`)."""
        return {k for k, fx in enumerate(self.fixture_objects) if collide(self.object_fcl, fx)}

    def object_fixture_distance(self, k: int) -> float:
        """The distance (m) from the placed object to fixture ``k``; 0 when they touch or overlap."""
        return float(fcl.distance(self.object_fcl, self.fixture_objects[k], fcl.DistanceRequest(), fcl.DistanceResult()))

    def object_robot_distance(self) -> float:
        """The smallest distance (m) from the placed object to any robot shape (0 when touching)."""
        return min(float(fcl.distance(self.object_fcl, o, fcl.DistanceRequest(), fcl.DistanceResult()))
                   for o in self.robot.objects)

    def shape_names(self, indices) -> list[str]:
        return [self.robot.shapes[i].name for i in indices]

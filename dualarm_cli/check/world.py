"""The validator's collision world: the robot's shapes, the fixtures and the object, in python-fcl.

Queries go through python-fcl's dynamic AABB tree broad phase
(``fcl.DynamicAABBTreeCollisionManager``): the robot's shapes in one manager, refitted per
configuration, the fixtures in a static one, the object as a single object. Each pair the
broad phase proposes is decided by ``fcl.collide``; touching counts as a collision.
"""

from __future__ import annotations

from dataclasses import dataclass

import fcl
import numpy as np
import trimesh

from .robot import CheckRobot, fcl_mesh, fcl_transform

_REQUEST = fcl.CollisionRequest(num_max_contacts=1, enable_contact=True)


@dataclass(frozen=True)
class Body:
    """A named triangle mesh: ``mesh`` a trimesh in its own frame (the object) or in the world (a fixture)."""

    name: str
    mesh: trimesh.Trimesh


def _collect(o1, o2, hits: list) -> bool:
    result = fcl.CollisionResult()
    if fcl.collide(o1, o2, _REQUEST, result):
        contact = result.contacts[0]
        hits.append((id(contact.o1), id(contact.o2)))
    return False


class World:
    """The robot, the fixtures (``Body`` in world coordinates) and optionally the object (``Body``, object frame)."""

    def __init__(self, robot: CheckRobot, fixtures: list[Body], obj: Body | None):
        self.robot = robot
        self.fixtures = fixtures
        self.fixture_geometries = [fcl_mesh(f.mesh.vertices, f.mesh.faces) for f in fixtures]
        self.fixture_of = {id(g): k for k, g in enumerate(self.fixture_geometries)}
        self.fixture_objects = [fcl.CollisionObject(g) for g in self.fixture_geometries]
        self.fixture_manager = fcl.DynamicAABBTreeCollisionManager()
        self.fixture_manager.registerObjects(self.fixture_objects)
        self.fixture_manager.setup()
        self.object = obj
        if obj is not None:
            self.object_geometry = fcl_mesh(obj.mesh.vertices, obj.mesh.faces)
            self.object_fcl = fcl.CollisionObject(self.object_geometry)

    def set_configuration(self, q: np.ndarray) -> None:
        """Place the robot's shapes at configuration ``q`` (nq,)."""
        self.robot.frames(q)
        self.robot.place_shapes()

    def self_collisions(self) -> list[tuple[int, int]]:
        """Pairs of robot shapes (indices, i < j) in contact that the pair list checks."""
        hits: list = []
        self.robot.manager.collide(hits, _collect)
        pairs = {tuple(sorted((self.robot.shape_of[a], self.robot.shape_of[b]))) for a, b in hits}
        return sorted(p for p in pairs if p in self.robot.self_pairs)

    def robot_fixture_collisions(self) -> list[tuple[int, int]]:
        """(robot shape, fixture) index pairs in contact."""
        hits: list = []
        self.robot.manager.collide(self.fixture_manager, hits, _collect)
        out = set()
        for a, b in hits:
            shape, fixture = (a, b) if a in self.robot.shape_of else (b, a)
            out.add((self.robot.shape_of[shape], self.fixture_of[fixture]))
        return sorted(out)

    def place_object(self, T_world_object: np.ndarray) -> None:
        self.object_fcl.setTransform(fcl_transform(T_world_object))

    def object_robot_collisions(self) -> set[int]:
        """Robot shapes in contact with the object (after :meth:`place_object`)."""
        hits: list = []
        self.robot.manager.collide(self.object_fcl, hits, _collect)
        return {self.robot.shape_of[a if a in self.robot.shape_of else b] for a, b in hits}

    def object_fixture_collisions(self) -> set[int]:
        """Fixtures in contact with the object (after :meth:`place_object`)."""
        hits: list = []
        self.fixture_manager.collide(self.object_fcl, hits, _collect)
        return {self.fixture_of[a if a in self.fixture_of else b] for a, b in hits}

    def object_fixture_distance(self, k: int) -> float:
        """The distance (m) from the placed object to fixture ``k``; 0 when they touch or overlap."""
        return float(fcl.distance(self.object_fcl, self.fixture_objects[k], fcl.DistanceRequest(), fcl.DistanceResult()))

    def object_robot_distance(self) -> float:
        """The smallest distance (m) from the placed object to any robot shape (0 when touching)."""
        return min(float(fcl.distance(self.object_fcl, o, fcl.DistanceRequest(), fcl.DistanceResult()))
                   for o in self.robot.objects)

    def shape_names(self, indices) -> list[str]:
        return [self.robot.shapes[i].name for i in indices]

"""The clearance a viewer shows: the smallest distance of each clearance class at one configuration, with its pair
and nearest points, computed by `dualarm check`'s own cell (python-fcl, :mod:`dualarm_cli.check`), and the check's
report of the whole motion (per class, where it comes closest), which the viewer's "closest approach" buttons use.

Pairs are those :func:`~dualarm_cli.check.classes.body_pairs` lists, judged per segment as the check judges them
(:func:`~dualarm_cli.check.classes.segment_classes`); a pair whose world boxes are farther apart than the nearest
distance found so far for its class is not queried (the boxes' gap bounds the distance from below).
"""

from __future__ import annotations

from dataclasses import dataclass

import fcl
import numpy as np

from ..check import check_plan
from ..check.cell import Cell, Tally
from ..check.classes import CLASSES, NOT_JUDGED, body_pairs, segment_classes, segment_margins
from ..check.document import read_document
from ..poses import invert

_PRIMITIVES = (fcl.Box, fcl.Cylinder, fcl.Sphere)


@dataclass(frozen=True)
class Approach:
    """The nearest pair of one clearance class at one configuration: ``distance`` (m; 0 when touching), the two
    bodies' names (the check's: ``link/index``, a fixture's name, ``object``), their nearest points (3,) world m,
    and the class's ``margin`` (m) in that segment."""

    cls: str
    distance: float
    shapes: tuple[str, str]
    points: tuple[np.ndarray, np.ndarray]
    margin: float


class LiveClearance:
    """The check's cell of a plan (its decoded JSON ``document``; ``scene``: the user's scene TOML or None) and, per
    segment, the class of every pair; :meth:`at` measures a configuration."""

    def __init__(self, document: dict, scene=None):
        self.doc = read_document(document)
        self.cell = Cell(self.doc, Tally(), scene)
        world = self.cell.world
        self.names = world.body_names()
        self.a, self.b = body_pairs(world)
        robot = self.cell.robot
        self.column = [self.doc.motion.joint_names.index(n) for n in robot.names]
        segments = self.doc.motion.segments
        rows = [np.asarray(s.q, dtype=float)[:, self.column] for s in segments]
        self.classes = [segment_classes(self.cell, segments, i, q, self.a, self.b, self.doc.is_plan)
                        for i, q in enumerate(rows)]
        self.margins = [segment_margins(self.doc, s) for s in segments]
        n = len(robot.shapes)
        self.primitive = np.array([isinstance(g, _PRIMITIVES) for g in robot.geometries]
                                  + [False] * (len(world.bodies) - n))

    def at(self, segment: int, row: np.ndarray) -> list[Approach]:
        """The nearest pair of every class judged in ``segment`` at the motion row ``row`` (J,) (in the motion's
        ``joint_names`` order), nearest first."""
        cell, seg = self.cell, self.doc.motion.segments[segment]
        robot, world = cell.robot, cell.world
        robot.frames(np.asarray(row, dtype=float)[self.column])
        robot.shape_poses()
        if world.object is not None:
            world.place_object(self._object_pose(seg))
        centre, half = world.boxes()
        gap = np.linalg.norm(np.maximum(np.abs(centre[self.a] - centre[self.b]) - half[self.a] - half[self.b], 0.0),
                             axis=1)
        classes, bodies, found = self.classes[segment], world.bodies, []
        for c in np.unique(classes[classes != NOT_JUDGED]):
            best = None
            for k in (idx := np.flatnonzero(classes == c))[np.argsort(gap[idx], kind="stable")]:
                if best is not None and gap[k] >= best[0]:
                    break
                d, points = self._distance(bodies, int(self.a[k]), int(self.b[k]))
                if best is None or d < best[0]:
                    best = (d, int(k), points)
            d, k, points = best
            found.append(Approach(CLASSES[c], d, (self.names[self.a[k]], self.names[self.b[k]]), points,
                                  float(self.margins[segment][c])))
        return sorted(found, key=lambda a: a.distance)

    def _object_pose(self, seg) -> np.ndarray:
        """Where the object is after ``robot.frames``: on its first holder's tool (right before left), else at rest."""
        if not seg.holding:
            return seg.T_world_object
        side = next(s for s in ("right", "left") if s in seg.holding)
        return self.cell.robot.tool_pose(side) @ invert(seg.holding[side].T_object_tool)

    def _distance(self, bodies, a: int, b: int) -> tuple[float, tuple[np.ndarray, np.ndarray]]:
        """python-fcl's distance (m) of bodies ``a`` and ``b`` and their nearest points; two overlapping primitives
        give minus the depth, a mesh that touches anything 0 (python-fcl gives meshes no depth)."""
        n = len(self.cell.robot.shapes)
        for i in (a, b):
            if i < n:
                self.cell.robot.place_shape(i)
        both = bool(self.primitive[a] and self.primitive[b])
        result = fcl.DistanceResult()
        d = float(fcl.distance(bodies[a], bodies[b], fcl.DistanceRequest(enable_nearest_points=True,
                                                                           enable_signed_distance=both), result))
        points = (np.array(result.nearest_points[0], dtype=float), np.array(result.nearest_points[1], dtype=float))
        return (d if d >= 0 or both else 0.0), points


def checked_approaches(document: dict, scene=None) -> dict:
    """`dualarm check`'s ``clearance`` figures of a plan (per class: ``clearance``, ``segment``, ``t``,
    ``shapes``, ``margin``, ``verdict``; docs/contract.md), the plan's own when it carries them (a top-level
    ``clearance`` object of that form), else from running the check."""
    if isinstance(document.get("clearance"), dict):
        return document["clearance"]
    return check_plan(document, scene).clearance or {}

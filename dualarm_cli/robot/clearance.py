"""Clearance classes of collision pairs and the continuous bound's reach of each joint (docs/clearance.md).

Every collision pair of a :class:`~.collision.CollisionChecker` belongs, in a given
:class:`MarginContext` (who holds, who takes, near a rest, both hands on the object), to one
clearance class of :data:`~dualarm_cli.params.CLEARANCE_CLASSES`, or to :data:`GRASP`: a hand's
own contact with the object it holds or closes on (no margin, and no continuous bound: it is
meant to touch). The checker turns the classes into one coal ``security_margin`` per pair.

:func:`joint_reach` bounds how far any point carried by a joint can be from its axis, whatever
the joints after it: the sum of the joint offsets from it to each link, plus the farthest point
of that link's geometry (its local bounding box's sphere), plus the travel of any prismatic
joint on the way. Metres.
"""

from __future__ import annotations

from dataclasses import dataclass, replace

import numpy as np
import pinocchio as pin

from ..io.robotfile import SIDES
from ..params import ClearanceParams

GRASP = "grasp"     # a hand on the object it holds or closes on: contact allowed, no margin


@dataclass(frozen=True)
class MarginContext:
    """What decides a pair's class: the sides that ``hold`` the object (their hand on it is the grasp), the side whose
    fingers ``close`` on it or open off it (also the grasp), the sides that ``take`` or release it with open fingers
    (``fingers_object``), the sides ``near`` a rest (their gripper: ``hand_fixture_near``), ``both_hands`` on the
    object at a handover (``hand_hand``), and
    ``overrides`` (class, metres) pairs: a segment's tighter margins; ``motion``: the configurations are samples of a
    motion (each pair then keeps margin + eps, the continuous bound's) rather than postures of their own (margin)."""

    holding: tuple[str, ...] = ()
    closing: tuple[str, ...] = ()
    taking: tuple[str, ...] = ()
    near: tuple[str, ...] = ()
    both_hands: bool = False
    overrides: tuple[tuple[str, float], ...] = ()
    motion: bool = True


class PairClasses:
    """The parts of each collision pair of ``gm`` (``kind``: arm, hand, fingers, body, object, fixture; a side for the
    first three) and their clearance class in a :class:`MarginContext`."""

    def __init__(self, robot, gm: pin.GeometryModel, fixture_geoms: set[int]):
        side_of = _joint_sides(robot)
        fingers = {j: s for s in SIDES for j in robot.finger_joint_ids[s]}
        hands = {j: s for s in SIDES for j in robot.hand_joint_ids[s]}

        def part(g: int) -> tuple[str, str | None]:
            if g in fixture_geoms:
                return "fixture", None
            if gm.geometryObjects[g].name == "object":
                return "object", None
            j = gm.geometryObjects[g].parentJoint
            if j in fingers:
                return "fingers", fingers[j]
            if j in hands:
                return "hand", hands[j]
            return ("arm", side_of[j]) if side_of.get(j) else ("body", None)

        rank = {"arm": 0, "hand": 0, "fingers": 0, "body": 0, "object": 1, "fixture": 2}
        self.parts = []
        for pair in gm.collisionPairs:
            a, b = sorted((part(pair.first), part(pair.second)), key=lambda p: rank[p[0]])
            self.parts.append((a, b))
        self._cache: dict[MarginContext, np.ndarray] = {}

    def classes(self, context: MarginContext) -> np.ndarray:
        """``(n_pairs,)`` class names in ``context`` (cached; its overrides and ``motion`` do not change them)."""
        context = replace(context, overrides=(), motion=True)
        if context not in self._cache:
            self._cache[context] = np.array([_class_of(a, b, context) for a, b in self.parts])
        return self._cache[context]

    def margins(self, context: MarginContext, clearance: ClearanceParams, eps: float) -> np.ndarray:
        """``(n_pairs,)`` coal security margins: each class's margin (or the context's override) plus ``eps``; 0 for
        :data:`GRASP` pairs."""
        values = {**clearance.margins(), **dict(context.overrides)}
        classes = self.classes(replace(context, overrides=(), motion=True))
        extra = eps if context.motion else 0.0
        return np.array([0.0 if c == GRASP else max(0.0, values[c] + extra) for c in classes])


def _class_of(a: tuple[str, str | None], b: tuple[str, str | None], ctx: MarginContext) -> str:
    """The class of a pair of parts ``a``, ``b`` (robot before object before fixture) in ``ctx``."""
    (ka, sa), (kb, sb) = a, b
    gripper = ka in ("hand", "fingers")
    if kb == "fixture":
        if ka == "object":
            return "object_fixture"
        return "hand_fixture_near" if gripper and sa in ctx.near else "robot_fixture"
    if kb == "object":
        if gripper and (sa in ctx.holding or sa in ctx.closing):
            return GRASP
        if gripper and sa in ctx.taking:
            return "fingers_object"
        return "robot_object"
    if sa and sb and sa != sb:
        return "hand_hand" if ctx.both_hands and gripper and kb in ("hand", "fingers") else "arm_arm"
    return "self"


def _joint_sides(robot) -> dict[int, str]:
    """Joint id -> the side of the arm whose chain it is on (at or after the arm's first joint)."""
    model = robot.model
    first = {side: model.getJointId(robot.spec.arms[side].joints[0]) for side in SIDES}
    out = {}
    for j in range(1, model.njoints):
        k = j
        while k:
            hit = [s for s in SIDES if first[s] == k]
            if hit:
                out[j] = hit[0]
                break
            k = model.parents[k]
    return out


def geometry_radius(geom: pin.GeometryObject) -> float:
    """The farthest any point of ``geom`` lies from its parent joint's origin (m): its local bounding box's sphere."""
    shape = geom.geometry
    shape.computeLocalAABB()
    centre = geom.placement.translation + geom.placement.rotation @ np.asarray(shape.aabb_center)
    return float(np.linalg.norm(centre) + shape.aabb_radius)


def joint_reach(model: pin.Model, gm: pin.GeometryModel, extra: dict[int, float] | None = None) -> np.ndarray:
    """``(nq,)`` per configuration coordinate: the farthest a point its joint carries can be from its axis (m); 1 for a
    prismatic joint (a point moves as far as it slides). ``extra``: joint id -> a radius about that joint's origin of
    more geometry it carries (a held object)."""
    radius = np.zeros(model.njoints)          # farthest geometry about each joint's own origin
    for geom in gm.geometryObjects:
        if geom.parentJoint:
            radius[geom.parentJoint] = max(radius[geom.parentJoint], geometry_radius(geom))
    for j, r in (extra or {}).items():
        radius[j] = max(radius[j], r)
    prismatic = [j for j in range(1, model.njoints) if _prismatic(model.joints[j].shortname())]
    slide = np.zeros(model.njoints)
    for j in prismatic:
        idx = model.idx_qs[j]
        slide[j] = float(max(abs(model.lowerPositionLimit[idx]), abs(model.upperPositionLimit[idx])))
    reach = radius.copy()                     # reach[j]: about joint j's origin, of everything after it
    for j in range(model.njoints - 1, 0, -1):  # children have larger ids than their parents
        p = model.parents[j]
        if p:
            offset = float(np.linalg.norm(model.jointPlacements[j].translation)) + slide[j]
            reach[p] = max(reach[p], offset + reach[j])
    out = np.zeros(model.nq)
    for j in range(1, model.njoints):
        out[model.idx_qs[j]] = 1.0 if j in prismatic else reach[j]
    return out


def _prismatic(shortname: str) -> bool:
    """A pinocchio joint type name of a prismatic joint (PX, PY, PZ, PrismaticUnaligned; not Planar)."""
    return shortname.startswith("JointModelP") and not shortname.startswith("JointModelPlanar")

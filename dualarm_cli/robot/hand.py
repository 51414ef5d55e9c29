"""The hand of each arm, from the robot's own collision model: the one hand model of the house.

The hand is every collision geometry that moves rigidly with the tool frame's joint (the last
arm link, the palm, the wrist camera mount...) plus the geometries of the finger links
(:func:`hand_geometries`). The same selection, read from :class:`~dualarm_cli.robot.model.Robot`'s
collision model (no second parse of the URDF), gives

- :func:`load_hand`: the grasp filter's :class:`~dualarm_cli.grasping.hand.HandModel`, the shapes as
  plain data in the tool frame (it pickles; :class:`~dualarm_cli.grasping.hand.HandCollider` turns
  them into coal geometries), and
- :class:`FreeHands`: the hand-alone test of a query, the same geometries on a free-flyer joint at
  the tool frame against the fixtures (pinocchio's batched broad phase).
"""

from __future__ import annotations

from typing import Sequence

import coal
import numpy as np
import pinocchio as pin

from ..errors import InputError
from ..grasping.hand import HandModel, HandShape
from ..io.robotfile import SIDES
from ..part import coal_mesh
from .collision import CollisionChecker, Obstacle, activate, quaternions_xyzw
from .model import Robot

_LINEAR_TOL = 1e-6      # m: finger shapes must move along a straight line, linearly in the width
_JAW_TOL = 1e-4         # m: the URDF pads must be `width` apart for the TOML's finger mapping


def hand_joints(robot: Robot, side: str) -> tuple[int, list[int]]:
    """The joint that carries the ``side`` tool frame (the wrist) and the finger joints, ids in ``robot.model``."""
    tool = robot.model.getFrameId(robot.spec.arms[side].tool_frame)
    return robot.model.frames[tool].parentJoint, sorted(robot.finger_joint_ids[side])


def hand_geometries(robot: Robot, side: str) -> list[int]:
    """Indices in ``robot.collision_model`` of the ``side`` hand's geometries (on the wrist or a finger joint)."""
    wrist, fingers = hand_joints(robot, side)
    joints = {wrist, *fingers}
    return [i for i, g in enumerate(robot.collision_model.geometryObjects) if g.parentJoint in joints]


def load_hand(robot: Robot, side: str) -> HandModel:
    """The hand of arm ``side`` from the robot's collision geometry (:func:`hand_geometries`).

    Raises :class:`InputError` when the fingers do not translate linearly with the jaw
    width, or when the URDF pads are not ``width`` apart at the widths the robot
    description maps (its ``finger_offset`` / ``finger_per_width`` disagree with the URDF).
    """
    spec = robot.spec
    gripper = spec.arms[side].gripper
    where = f"robot description {spec.path}: [arms.{side}]"
    w0, w1 = gripper.min_width, gripper.max_width
    shapes = _moving_shapes(robot, side, where)
    pads, pad_center = _pads(shapes, gripper.closing_axis, w0, w1, gripper.pad_geometries, where)
    approach = gripper.approach_axis

    def extent(i: int, sign: float) -> float:
        return sign * shapes[i].support(shapes[i].T_tool_shape(w0)[None], sign * approach)[0]

    pad_span = (float(max(extent(i, -1.0) for i in pads)), float(min(extent(i, 1.0) for i in pads)))
    fingertip = float(max(extent(i, 1.0) for i, s in enumerate(shapes) if np.any(s.motion)))
    return HandModel(side=side, tool_frame=spec.arms[side].tool_frame, shapes=shapes, pads=pads,
                     pad_center=pad_center, closing_axis=gripper.closing_axis, approach_axis=approach,
                     min_width=w0, max_width=w1, pad_span=pad_span, fingertip=fingertip)


def _moving_shapes(robot: Robot, side: str, where: str) -> tuple[HandShape, ...]:
    """The hand's shapes in the tool frame at jaw width 0 and their motion ``(3,)`` per metre of width
    (from its poses at the smallest, largest and middle widths: InputError unless the motion is linear)."""
    model, geom = robot.model, robot.collision_model
    gripper = robot.spec.arms[side].gripper
    tool_id = model.getFrameId(robot.spec.arms[side].tool_frame)
    members = hand_geometries(robot, side)

    def shape_poses(width: float) -> np.ndarray:
        q = pin.neutral(model)
        for name, value in zip(gripper.finger_joints, gripper.finger_values(width)):
            q[model.idx_qs[model.getJointId(name)]] = value
        data, gdata = model.createData(), geom.createData()
        pin.framesForwardKinematics(model, data, q)
        pin.updateGeometryPlacements(model, data, geom, gdata, q)
        T_tool_world = data.oMf[tool_id].inverse()
        return np.stack([(T_tool_world * gdata.oMg[i]).homogeneous for i in members])

    w0, w1 = gripper.min_width, gripper.max_width
    T_min, T_max, T_mid = shape_poses(w0), shape_poses(w1), shape_poses((w0 + w1) / 2)
    motion = (T_max[:, :3, 3] - T_min[:, :3, 3]) / (w1 - w0)
    linear = (np.abs(T_mid[:, :3, 3] - (T_min[:, :3, 3] + T_max[:, :3, 3]) / 2).max() < _LINEAR_TOL
              and np.abs(T_max[:, :3, :3] - T_min[:, :3, :3]).max() < _LINEAR_TOL)
    if not linear:
        raise InputError(f"{where}: the finger shapes do not translate linearly with the jaw width; "
                         "only parallel-jaw grippers with prismatic fingers are supported")
    shapes = []
    for k, i in enumerate(members):
        T0 = T_min[k].copy()
        T0[:3, 3] -= w0 * motion[k]
        shapes.append(_shape(geom.geometryObjects[i], T0, motion[k], where))
    return tuple(shapes)


def _shape(obj, T0: np.ndarray, motion: np.ndarray, where: str) -> HandShape:
    g = obj.geometry
    motion = np.where(np.abs(motion) < _LINEAR_TOL, 0.0, motion)
    common = dict(name=obj.name, T_tool_shape0=T0, motion=motion)
    if isinstance(g, coal.Box):
        return HandShape(kind="box", size=np.asarray(g.halfSide, dtype=float).copy(), **common)
    if isinstance(g, coal.Cylinder):
        return HandShape(kind="cylinder", size=np.array([g.radius, g.halfLength, 0.0]), **common)
    if isinstance(g, coal.Capsule):
        return HandShape(kind="capsule", size=np.array([g.radius, g.halfLength, 0.0]), **common)
    if isinstance(g, coal.Sphere):
        return HandShape(kind="sphere", size=np.array([g.radius, 0.0, 0.0]), **common)
    if isinstance(g, coal.BVHModelBase):
        vertices = np.array(g.vertices(), dtype=float) * np.asarray(obj.meshScale)    # (V, 3); vertices(i) is deprecated
        faces = np.array([[t[0], t[1], t[2]] for t in (g.tri_indices(i) for i in range(g.num_tris))], dtype=np.int64)
        return HandShape(kind="mesh", size=np.zeros(3), vertices=vertices, faces=faces, **common)
    raise InputError(f"{where}: collision shape {obj.name!r} of type {type(g).__name__} is not supported "
                     "(boxes, cylinders, capsules, spheres and meshes are)")


def _pads(shapes: tuple[HandShape, ...], closing: np.ndarray, w0: float, w1: float, named: tuple[str, ...],
          where: str) -> tuple[tuple[int, int], np.ndarray]:
    """The pads (``+closing`` side first) and the point midway between them.

    The pads are the shapes ``named`` in the robot description (``pad_geometries``) or,
    without names, the innermost finger shape on each side of the closing axis.
    """

    def inner_face(i: int, sign: float, width: float) -> float:
        """``closing . x`` of the face of shape ``i`` that looks at the hand's centre."""
        s = shapes[i]
        return sign * -s.support(s.T_tool_shape(width)[None], -sign * closing)[0]

    pads = []
    for sign in (1.0, -1.0):
        # finger shapes on this side that do not reach across the middle (a finger's mount does); a pad
        # of a hand that closes fully (min_width 0) has its face on the middle, within round-off
        side = [i for i, s in enumerate(shapes)
                if sign * (s.motion @ closing) > 0 and inner_face(i, sign, w0) * sign > -_LINEAR_TOL]
        if named:
            side = [i for i in side if shapes[i].name in named]
        if not side:
            raise InputError(f"{where}: no {'pad_geometries ' if named else ''}finger shape opens along "
                             f"{'+' if sign > 0 else '-'}closing_axis")
        pads.append(min(side, key=lambda i: sign * inner_face(i, sign, w0)))
    for width in (w0, w1):
        gap = inner_face(pads[0], 1.0, width) - inner_face(pads[1], -1.0, width)
        if abs(gap - width) > _JAW_TOL:
            raise InputError(f"{where}: at jaw width {width * 1000:.2f} mm the URDF finger pads are "
                             f"{gap * 1000:.2f} mm apart; fix finger_offset / finger_per_width")
    centres = []
    for i in pads:
        T = shapes[i].T_tool_shape(w0)[None]
        lo = np.array([-shapes[i].support(T, -e)[0] for e in np.eye(3)])
        hi = np.array([shapes[i].support(T, e)[0] for e in np.eye(3)])
        centres.append((lo + hi) / 2)
    centre = (centres[0] + centres[1]) / 2
    middle = (inner_face(pads[0], 1.0, w0) + inner_face(pads[1], -1.0, w0)) / 2
    centre += (middle - centre @ closing) * closing
    return (pads[0], pads[1]), centre


class FreeHands:
    """Each hand alone, free in the world at a tool pose, against the fixtures: which grasps put the hand into a
    fixture before IK solves them (the IK of grasps whose fingers go under the table is most of a query's IK).

    The hand is the robot's own collision geometry on the wrist and the fingers (:func:`hand_geometries`,
    the ``hand`` and ``fingers`` of :class:`CollisionChecker`), carried by a free-flyer joint at the
    tool frame and the fingers by copies of their joints; the fixtures are the same meshes. So a
    hand that hits a fixture here hits it in :class:`CollisionChecker` at any IK solution of that
    tool pose, up to the IK tolerance (1e-4 m, 1e-3 rad). One batched C++ call, as there.
    """

    def __init__(self, robot: Robot, fixtures: Sequence[Obstacle] = (), threads: int = 1):
        self.robot = robot
        self.threads = max(1, int(threads))
        self.names = tuple(fx.name for fx in fixtures)
        full, data = robot.model, robot.model.createData()
        q0 = robot.q_home.copy()
        for side in SIDES:
            q0[robot.finger_index[side]] = 0.0               # the finger joints at their zero: placements are theirs
        pin.framesForwardKinematics(full, data, q0)
        self._models: dict[str, tuple] = {}
        for side in SIDES:
            tool = full.getFrameId(robot.spec.arms[side].tool_frame)
            wrist, fingers = hand_joints(robot, side)
            T_tool_wrist = data.oMf[tool].inverse() * data.oMi[wrist]
            model, gm = pin.Model(), pin.GeometryModel()
            joints = {wrist: model.addJoint(0, pin.JointModelFreeFlyer(), pin.SE3.Identity(), f"{side}_free_hand")}
            for j in fingers:
                parent = full.parents[j]
                if parent not in joints:
                    raise InputError(f"robot description {robot.spec.path}: finger joint {full.names[j]} does not hang "
                                     f"from the {side} arm's last joint or another finger; FreeHands needs that")
                placement = (T_tool_wrist if parent == wrist else pin.SE3.Identity()) * full.jointPlacements[j]
                joints[j] = model.addJoint(joints[parent], full.joints[j], placement, full.names[j])
            hand = []
            for g in (robot.collision_model.geometryObjects[i] for i in hand_geometries(robot, side)):
                placement = (T_tool_wrist if g.parentJoint == wrist else pin.SE3.Identity()) * g.placement
                hand.append(gm.addGeometryObject(pin.GeometryObject(g.name, joints[g.parentJoint], placement,
                                                                    g.geometry)))
            groups = []
            for fx in fixtures:
                f = gm.addGeometryObject(pin.GeometryObject(fx.name, 0, 0, pin.SE3(np.asarray(fx.T_world_obstacle, float)),
                                                            coal_mesh(fx.vertices, fx.faces)))
                groups.append(CollisionChecker._add_pairs(gm, [(h, f) for h in hand]))
            fingers = np.array([model.idx_qs[joints[j]] for j in robot.finger_joint_ids[side]], dtype=np.int64)
            pool = pin.BroadPhaseManagerPool_DynamicAABBTreeCollisionManager(model, gm, self.threads)
            self._models[side] = (model.nq, fingers, groups, len(gm.collisionPairs), pool)

    def hits(self, side: str, T_world_tool: np.ndarray, widths: np.ndarray) -> np.ndarray:
        """``(N,)`` bool: the ``side`` hand at tool poses ``T_world_tool`` (N, 4, 4), opened to ``widths`` (N,) m,
        hits a fixture."""
        nq, fingers, groups, n_pairs, pool = self._models[side]
        if not groups or not len(T_world_tool):
            return np.zeros(len(T_world_tool), bool)
        activate(pool, np.ones(n_pairs, bool))
        return self._query(side, T_world_tool, widths)

    def first_hit(self, side: str, T_world_tool: np.ndarray, widths: np.ndarray) -> np.ndarray:
        """``(N,)`` int: as :meth:`hits`, the index (into :attr:`names`) of the first fixture the hand hits, -1 where
        none (one query per fixture: for messages)."""
        nq, fingers, groups, n_pairs, pool = self._models[side]
        out = np.full(len(T_world_tool), -1, dtype=np.int64)
        todo = np.arange(len(T_world_tool))
        for k, pairs in enumerate(groups):
            if not len(todo):
                break
            mask = np.zeros(n_pairs, bool)
            mask[pairs] = True
            activate(pool, mask)
            hit = self._query(side, T_world_tool[todo], widths[todo])
            out[todo[hit]] = k
            todo = todo[~hit]
        return out

    def _query(self, side: str, T_world_tool: np.ndarray, widths: np.ndarray) -> np.ndarray:
        nq, fingers, groups, n_pairs, pool = self._models[side]
        T = np.asarray(T_world_tool, dtype=float).reshape(-1, 4, 4)
        q = np.zeros((len(T), nq))
        q[:, :3] = T[:, :3, 3]
        q[:, 3:7] = quaternions_xyzw(T[:, :3, :3])
        q[:, fingers] = self.robot.finger_values(side, widths)
        return np.asarray(pin.computeCollisionsInParallel(self.threads, pool, np.asfortranarray(q.T), True), dtype=bool)

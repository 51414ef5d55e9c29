"""The robot loaded from its description: full pinocchio model, collision model, one reduced model per arm.

:func:`load_robot` builds a :class:`Robot` from a :class:`~dualarm_cli.io.robotfile.RobotSpec`.
Each object owns one pinocchio model and its data (as pink's ``Configuration`` does):
:class:`Robot` the full robot, :class:`ArmModel` one arm with every other joint locked at
home. The collision model (coal geometry, SRDF-disabled pairs removed) is built with the
robot; the visual meshes (slow: DAE files) are not loaded here (``dualarm show`` loads them).
"""

from __future__ import annotations

from pathlib import Path
from typing import Sequence

import numpy as np
import pinocchio as pin

from ..errors import InputError
from ..io.robotfile import SIDES, ArmSpec, RobotSpec
from .kinematics import Chain, chain_from_model, fk


class ArmModel:
    """One arm as a pinocchio model of its 7 joints, the rest of the robot locked at home.

    ``chain`` holds the same kinematics as plain arrays for the batched solvers;
    ``q_index`` gives the arm joints' positions in the full robot's configuration vector.
    """

    def __init__(self, spec: ArmSpec, full: pin.Model, q_home: np.ndarray):
        self.spec = spec
        self.side = spec.side
        arm_joint_ids = [_joint_id(full, name) for name in spec.joints]
        lock = [j for j in range(1, full.njoints) if j not in arm_joint_ids]
        self.model: pin.Model = pin.buildReducedModel(full, lock, q_home)
        self.data: pin.Data = self.model.createData()
        if not self.model.existFrame(spec.tool_frame):
            raise InputError(f"robot description: tool frame {spec.tool_frame!r} of the {self.side} arm "
                             "is not a frame of the URDF; fix tool_frame")
        self.tool_frame_id = self.model.getFrameId(spec.tool_frame)
        self.q_index = np.array([full.idx_qs[j] for j in arm_joint_ids])
        self.lower = self.model.lowerPositionLimit.copy()
        self.upper = self.model.upperPositionLimit.copy()
        self.chain: Chain = chain_from_model(self.model, self.tool_frame_id, f"{self.side} arm")

    def fk(self, q: np.ndarray) -> np.ndarray:
        """``T_world_tool`` (4, 4) by pinocchio for arm joint values ``q`` (7,) in radians."""
        pin.framesForwardKinematics(self.model, self.data, np.asarray(q, dtype=float))
        return self.data.oMf[self.tool_frame_id].homogeneous.copy()


def read_urdf(urdf: Path, package_dirs: Sequence[Path], kind: str, what: str) -> tuple[pin.Model, pin.GeometryModel]:
    """pinocchio's model of ``urdf`` and its ``kind`` ("collision" or "visual") geometry model, the meshes found
    under ``package_dirs``: the one reader of a URDF (the robot layer's and ``dualarm show``'s, which has only
    a plan's paths). :class:`InputError` naming ``what`` when either cannot be read."""
    try:
        model = pin.buildModelFromUrdf(str(urdf))
    except (RuntimeError, ValueError) as exc:
        raise InputError(f"{what}: cannot read URDF {urdf} ({exc})") from None
    try:
        geometry = pin.buildGeomFromUrdf(model, str(urdf), {"collision": pin.COLLISION, "visual": pin.VISUAL}[kind],
                                         package_dirs=[str(p) for p in package_dirs])
    except (RuntimeError, ValueError) as exc:
        raise InputError(f"{what}: cannot load the meshes of {urdf} ({exc}); check package_dirs") from None
    return model, geometry


class Robot:
    """The whole robot: pinocchio model and data, collision model, per-arm models, home posture."""

    def __init__(self, spec: RobotSpec):
        self.spec = spec
        self.model, self.collision_model = read_urdf(spec.urdf, spec.package_dirs, "collision",
                                                     f"robot description {spec.path}")
        self.data: pin.Data = self.model.createData()
        self.q_home = pin.neutral(self.model)
        for name, value in spec.home.items():
            j = _joint_id(self.model, name)
            self.q_home[self.model.idx_qs[j]] = value
        self.arms: dict[str, ArmModel] = {side: ArmModel(spec.arms[side], self.model, self.q_home) for side in SIDES}
        self.finger_joint_ids = {side: [_joint_id(self.model, n) for n in spec.arms[side].gripper.finger_joints]
                                 for side in SIDES}
        self.finger_index = {side: np.array([self.model.idx_qs[j] for j in ids])
                             for side, ids in self.finger_joint_ids.items()}
        # the hand: what the last arm joint and the fingers carry
        self.hand_joint_ids = {side: {_joint_id(self.model, spec.arms[side].joints[-1]), *self.finger_joint_ids[side]}
                               for side in SIDES}
        # the limits every timing obeys, in configuration order (nq,): the URDF's velocities (rad/s, m/s) and the
        # description's [acceleration_limits] (rad/s^2; inf for a joint it does not name)
        self.velocity_limit: np.ndarray = np.asarray(self.model.velocityLimit, dtype=float).copy()
        self.acceleration_limit: np.ndarray = np.array([spec.acceleration_limits.get(n, np.inf)
                                                        for n in self.joint_names()])
        self.velocity_limit.setflags(write=False)
        self.acceleration_limit.setflags(write=False)
        self.collision_model.addAllCollisionPairs()
        try:
            pin.removeCollisionPairs(self.model, self.collision_model, str(spec.srdf))
        except (RuntimeError, ValueError) as exc:
            raise InputError(f"robot description {spec.path}: cannot read SRDF {spec.srdf} ({exc})") from None

    def configuration(self, q_arm: dict[str, np.ndarray] | None = None,
                      width: dict[str, np.ndarray | float] | None = None, n: int | None = None) -> np.ndarray:
        """Full configurations ``(N, nq)``: home, with the given arms' joints ``(N, 7)`` (rad) and jaw widths (m).

        ``width[side]`` is a scalar or ``(N,)``; fingers of a side without a width stay at home.
        """
        q_arm = q_arm or {}
        width = width or {}
        if n is None:
            sizes = [np.asarray(v).reshape(-1, 7).shape[0] for v in q_arm.values()]
            sizes += [np.size(v) for v in width.values() if np.ndim(v)]
            n = max(sizes, default=1)
        q = np.tile(self.q_home, (n, 1))
        for side, values in q_arm.items():
            q[:, self.arms[side].q_index] = np.asarray(values, dtype=float).reshape(-1, 7)
        for side, w in width.items():
            q[:, self.finger_index[side]] = self.finger_values(side, w)
        return q

    def finger_values(self, side: str, width: np.ndarray | float) -> np.ndarray:
        """Finger joint values ``(N, n_fingers)`` for jaw widths ``(N,)`` or a scalar (m), clipped to the jaw range."""
        g = self.spec.arms[side].gripper
        w = np.clip(np.atleast_1d(np.asarray(width, dtype=float)), g.min_width, g.max_width)
        return g.finger_offset + w[:, None] * g.finger_per_width

    def tool_pose(self, side: str, q: np.ndarray) -> np.ndarray:
        """``T_world_tool`` (N, 4, 4) of the ``side`` arm in full configurations ``q`` (N, nq).

        A held object is then at ``tool_pose(side, q) @ T_tool_object``.
        """
        arm = self.arms[side]
        return fk(arm.chain, np.atleast_2d(q)[:, arm.q_index])

    def joint_names(self) -> list[str]:
        """Names of the non-fixed joints, in configuration order (one value each for revolute/prismatic)."""
        return [self.model.names[j] for j in range(1, self.model.njoints)]


def load_robot(spec: RobotSpec) -> Robot:
    """The :class:`Robot` of a resolved description (model, collision model, arm models)."""
    return Robot(spec)


def _joint_id(model: pin.Model, name: str) -> int:
    if not model.existJointName(name):
        raise InputError(f"robot description: joint {name!r} is not in the URDF; fix the joint names")
    j = model.getJointId(name)
    if model.nqs[j] != 1:
        raise InputError(f"robot description: joint {name!r} has {model.nqs[j]} coordinates; "
                         "only revolute and prismatic joints are supported")
    return j

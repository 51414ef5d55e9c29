"""Batched forward kinematics and Jacobians of a serial revolute arm, as plain numpy arrays.

A :class:`Chain` is extracted once from a pinocchio arm model; the functions then work on
``(N, n)`` joint values (rad) at once. Poses are in the world frame of the URDF, metres.
"""

from __future__ import annotations

from dataclasses import dataclass

import numpy as np
import pinocchio as pin

from ..errors import InputError

REVOLUTE, PRISMATIC = 1, 2    # joint kinds of the compiled kernels' joint trees (robot/_sphere_kernel.py)
_AXES = {"JointModelRX": (1.0, 0.0, 0.0), "JointModelRY": (0.0, 1.0, 0.0), "JointModelRZ": (0.0, 0.0, 1.0)}


@dataclass(frozen=True)
class Chain:
    """A serial chain of revolute joints ending in a tool frame.

    Joint ``i``'s frame is ``T_{i-1} @ (R0[i], p0[i]) @ Rot(axis[i], q[i])`` (joint 0's parent is
    the world). Rotating by ``q`` about a unit axis ``a`` with skew matrix ``K`` is
    ``I + sin q K + (1 - cos q) K^2``, so ``R0[i] @ Rot = R0[i] + sin q B[i] + (1 - cos q) C[i]``
    with ``B = R0 K`` and ``C = R0 K^2``. ``R_tool, p_tool`` place the tool in the last joint's
    frame. ``shoulder`` (3,) is joint 0's origin in the world, which no joint moves, and
    ``reach`` (m) bounds the distance from it to the last joint's origin (which the last
    joint does not move, so a tool pose fixes it).
    """

    R0: np.ndarray       # (n, 3, 3)
    p0: np.ndarray       # (n, 3)
    axis: np.ndarray     # (n, 3)
    B: np.ndarray        # (n, 3, 3)
    C: np.ndarray        # (n, 3, 3)
    R_tool: np.ndarray   # (3, 3)
    p_tool: np.ndarray   # (3,)
    lower: np.ndarray    # (n,) rad
    upper: np.ndarray    # (n,) rad
    shoulder: np.ndarray  # (3,)
    reach: float         # m

    @property
    def n(self) -> int:
        """Number of joints."""
        return self.axis.shape[0]


def chain_from_model(model: pin.Model, tool_frame_id: int, what: str) -> Chain:
    """The :class:`Chain` of a pinocchio model whose joints 1..n form one revolute chain to the tool frame."""
    n = model.njoints - 1
    R0, p0, axes = np.zeros((n, 3, 3)), np.zeros((n, 3)), np.zeros((n, 3))
    for i in range(n):
        j = i + 1
        kind = model.joints[j].shortname()
        if model.parents[j] != i:
            raise InputError(f"{what}: joint {model.names[j]!r} does not follow {model.names[i]!r}; "
                             "the arm joints must form one serial chain")
        if kind in _AXES:
            axes[i] = _AXES[kind]
        elif kind == "JointModelRevoluteUnaligned":
            axes[i] = model.joints[j].extract().axis
        else:
            raise InputError(f"{what}: joint {model.names[j]!r} is {kind}; arm joints must be revolute")
        R0[i] = model.jointPlacements[j].rotation
        p0[i] = model.jointPlacements[j].translation
    frame = model.frames[tool_frame_id]
    if frame.parentJoint != n:
        raise InputError(f"{what}: tool frame {frame.name!r} is not carried by the last arm joint")
    K = np.zeros((n, 3, 3))
    K[:, 0, 1], K[:, 0, 2], K[:, 1, 2] = -axes[:, 2], axes[:, 1], -axes[:, 0]
    K -= K.transpose(0, 2, 1)
    B = R0 @ K
    C = B @ K
    reach = float(np.linalg.norm(p0[1:], axis=1).sum())
    lower = model.lowerPositionLimit.copy()
    upper = model.upperPositionLimit.copy()
    return Chain(R0=R0, p0=p0, axis=axes, B=B, C=C, R_tool=frame.placement.rotation.copy(),
                 p_tool=frame.placement.translation.copy(), lower=lower, upper=upper,
                 shoulder=p0[0].copy(), reach=reach)


def fk(chain: Chain, q: np.ndarray) -> np.ndarray:
    """``T_world_tool`` (N, 4, 4) for joint values ``q`` (N, n) in radians."""
    R, p = _forward(chain, np.atleast_2d(q))[:2]
    return _homogeneous(R, p)


def fk_jacobian(chain: Chain, q: np.ndarray) -> tuple[np.ndarray, np.ndarray, np.ndarray]:
    """Tool rotation ``(N, 3, 3)``, position ``(N, 3)`` and geometric Jacobian ``(N, 6, n)``.

    The Jacobian maps joint velocities to the tool's linear velocity (rows 0-2, m/s) and angular
    velocity (rows 3-5, rad/s), both in world axes (pinocchio's ``LOCAL_WORLD_ALIGNED``).
    """
    R, p, z, o = _forward(chain, np.atleast_2d(q))
    J = np.empty((p.shape[0], 6, chain.n))
    J[:, :3, :] = np.cross(z, p[:, None, :] - o).transpose(0, 2, 1)
    J[:, 3:, :] = z.transpose(0, 2, 1)
    return R, p, J


def _forward(chain: Chain, q: np.ndarray):
    """Tool rotation (N,3,3), position (N,3), joint axes (N,n,3) and joint origins (N,n,3) in the world."""
    s, c1 = np.sin(q), 1.0 - np.cos(q)
    N = q.shape[0]
    z = np.empty((N, chain.n, 3))
    o = np.empty((N, chain.n, 3))
    R = np.broadcast_to(np.eye(3), (N, 3, 3))
    p = np.zeros((N, 3))
    for i in range(chain.n):
        p = p + R @ chain.p0[i]
        L = chain.R0[i] + s[:, i, None, None] * chain.B[i] + c1[:, i, None, None] * chain.C[i]
        R = R @ L
        z[:, i] = R @ chain.axis[i]
        o[:, i] = p
    return R @ chain.R_tool, p + R @ chain.p_tool, z, o


def _homogeneous(R: np.ndarray, p: np.ndarray) -> np.ndarray:
    T = np.zeros((R.shape[0], 4, 4))
    T[:, :3, :3] = R
    T[:, :3, 3] = p
    T[:, 3, 3] = 1.0
    return T

"""Poses: parsing, JSON form, and SE(3) helpers on ``(4, 4)`` and ``(N, 4, 4)`` arrays.

A pose in JSON is ``{"xyz": [x, y, z], "quat_xyzw": [qx, qy, qz, qw]}``; on the
command line it is that JSON text or seven comma-separated numbers
``x,y,z,qx,qy,qz,qw``. Translations are in metres. ``T_a_b`` is the pose of frame b
in frame a.
"""

from __future__ import annotations

from typing import Any

import numpy as np

from .errors import InputError
from .io.jsonfile import loads_json

_QUAT_NORM_TOL = 1e-3
MAX_COORDINATE = 100.0   # m: a pose or point farther from the origin along an axis is not in any robot cell


def from_xyz_quat(xyz: Any, quat_xyzw: Any) -> np.ndarray:
    """The ``(4, 4)`` homogeneous matrix of a translation and a unit quaternion (x, y, z, w)."""
    from scipy.spatial.transform import Rotation  # imported when a pose is read (start-up of the other commands)

    T = np.eye(4)
    T[:3, :3] = Rotation.from_quat(np.asarray(quat_xyzw, dtype=float)).as_matrix()
    T[:3, 3] = np.asarray(xyz, dtype=float)
    return T


def to_xyz_quat(T: np.ndarray) -> tuple[np.ndarray, np.ndarray]:
    """Translation ``(3,)`` and unit quaternion ``(4,)`` (x, y, z, w, w >= 0) of a ``(4, 4)`` pose."""
    from scipy.spatial.transform import Rotation

    quat = Rotation.from_matrix(T[:3, :3]).as_quat()
    if quat[3] < 0:
        quat = -quat
    return T[:3, 3].copy(), quat


def pose_to_json(T: np.ndarray) -> dict:
    """The contract's JSON form of a ``(4, 4)`` pose."""
    xyz, quat = to_xyz_quat(T)
    return {"xyz": [float(v) for v in xyz], "quat_xyzw": [float(v) for v in quat]}


def pose_from_json(obj: Any, what: str = "pose") -> np.ndarray:
    """A ``(4, 4)`` pose from the contract's JSON form; ``what`` names the input in errors."""
    if not isinstance(obj, dict) or "xyz" not in obj or "quat_xyzw" not in obj:
        raise InputError(f'{what}: expected {{"xyz": [x, y, z], "quat_xyzw": [qx, qy, qz, qw]}}, got {obj!r}')
    xyz = _numbers(obj["xyz"], 3, what + " xyz")
    quat = _numbers(obj["quat_xyzw"], 4, what + " quat_xyzw")
    return _checked_pose(xyz, quat, what)


def parse_pose(text: str, what: str = "pose") -> np.ndarray:
    """A ``(4, 4)`` pose from command-line text: pose JSON or ``x,y,z,qx,qy,qz,qw``."""
    text = text.strip()
    if text.startswith("{"):
        return pose_from_json(loads_json(text, what, "give a pose as JSON or x,y,z,qx,qy,qz,qw"), what)
    values = _numbers(text.split(","), 7, what)
    return _checked_pose(values[:3], values[3:], what)


def parse_point(text: str, what: str = "point") -> np.ndarray:
    """A ``(3,)`` point from command-line text ``x,y,z``."""
    return _within_reach(_numbers(text.split(","), 3, what), what)


def _within_reach(xyz: np.ndarray, what: str) -> np.ndarray:
    if np.any(np.abs(xyz) > MAX_COORDINATE):
        raise InputError(f"{what}: position {[float(v) for v in xyz]} lies beyond {MAX_COORDINATE:g} m of the origin; "
                         "give metres in the robot's frame (--scale converts a mesh, not a pose)")
    return xyz


def _numbers(items: Any, n: int, what: str) -> np.ndarray:
    if not isinstance(items, (list, tuple)) or len(items) != n:
        raise InputError(f"{what}: expected {n} numbers, got {items!r}")
    try:
        values = np.array([float(v) for v in items], dtype=float)
    except (TypeError, ValueError):
        raise InputError(f"{what}: expected {n} numbers, got {items!r}") from None
    if not np.all(np.isfinite(values)):
        raise InputError(f"{what}: contains NaN or infinity ({list(items)}); give finite numbers")
    return values


def _checked_pose(xyz: np.ndarray, quat: np.ndarray, what: str) -> np.ndarray:
    _within_reach(xyz, what)
    norm = float(np.linalg.norm(quat))
    if abs(norm - 1.0) > _QUAT_NORM_TOL:
        raise InputError(f"{what}: quaternion {[float(v) for v in quat]} has norm {norm:.4f}; give a unit quaternion (x, y, z, w)")
    return from_xyz_quat(xyz, quat / norm)


def invert(T: np.ndarray) -> np.ndarray:
    """Inverse of one ``(4, 4)`` or a batch ``(N, 4, 4)`` of rigid transforms."""
    R = T[..., :3, :3]
    p = T[..., :3, 3]
    Rt = np.swapaxes(R, -1, -2)
    out = np.zeros_like(T)
    out[..., :3, :3] = Rt
    out[..., :3, 3] = -np.einsum("...ij,...j->...i", Rt, p)
    out[..., 3, 3] = 1.0
    return out


def transform_points(T: np.ndarray, points: np.ndarray) -> np.ndarray:
    """Apply a ``(4, 4)`` transform to ``(P, 3)`` points."""
    return points @ T[:3, :3].T + T[:3, 3]


def rotation_angle(R_a_b: np.ndarray) -> np.ndarray:
    """Rotation angle (rad) of one ``(3, 3)`` or a batch ``(N, 3, 3)`` of rotation matrices."""
    trace = np.trace(R_a_b, axis1=-2, axis2=-1)
    return np.arccos(np.clip((trace - 1.0) / 2.0, -1.0, 1.0))

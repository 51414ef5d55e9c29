"""The hand model of a parallel-jaw gripper in its tool frame, and its collision queries against a part.

:func:`dualarm_cli.robot.hand.load_hand` builds a :class:`HandModel` from the robot's own
collision model: every collision shape that moves rigidly with the tool frame (the last arm
link, the palm, the wrist camera mount...) plus the shapes of the finger links. Shapes are
kept as plain data in the tool frame, so the model pickles and needs no robot model at run
time; :class:`HandCollider` turns them into ``coal`` geometries.
"""

from __future__ import annotations

import copy
from dataclasses import dataclass

import coal
import numpy as np

from ..part import Part, coal_mesh

_SEPARATION = 1e-6      # m: a finger shape this far past the mesh is free (coal reports touching below ~0.5 um)


@dataclass(frozen=True)
class HandShape:
    """One collision primitive of the hand.

    ``kind`` is ``box`` (``size`` = half extents ``(3,)``), ``cylinder`` or ``capsule``
    (``size`` = ``(radius, half_length, 0)``, axis along the shape's z), ``sphere``
    (``size`` = ``(radius, 0, 0)``) or ``mesh`` (``vertices`` ``(K, 3)`` and ``faces``
    ``(J, 3)`` in the shape frame). Its pose in the tool frame at jaw width ``w`` (m)
    is ``T_tool_shape0`` translated by ``w * motion`` (``motion`` ``(3,)``, zero for
    shapes that do not move with the fingers).
    """

    name: str
    kind: str
    size: np.ndarray
    T_tool_shape0: np.ndarray
    motion: np.ndarray
    vertices: np.ndarray | None = None
    faces: np.ndarray | None = None

    def T_tool_shape(self, width: float) -> np.ndarray:
        """The shape's pose ``(4, 4)`` in the tool frame at jaw width ``width`` (m)."""
        T = self.T_tool_shape0.copy()
        T[:3, 3] += width * self.motion
        return T

    def support(self, T_frame_shape: np.ndarray, direction: np.ndarray) -> np.ndarray:
        """``max d . x`` over the shape placed at ``T_frame_shape`` ``(N, 4, 4)``; ``direction`` ``(3,)`` or ``(N, 3)``."""
        d = np.broadcast_to(direction, (len(T_frame_shape), 3))
        R, c = T_frame_shape[:, :3, :3], T_frame_shape[:, :3, 3]
        d_shape = np.einsum("nji,nj->ni", R, d)          # the direction in the shape frame
        centre = np.einsum("ni,ni->n", d, c)
        if self.kind == "box":
            return centre + np.abs(d_shape) @ self.size
        if self.kind == "sphere":
            return centre + self.size[0]
        radius, half_length = self.size[0], self.size[1]
        along = np.abs(d_shape[:, 2])
        if self.kind == "capsule":
            return centre + half_length * along + radius
        if self.kind == "cylinder":
            return centre + half_length * along + radius * np.sqrt(np.clip(1.0 - along ** 2, 0.0, None))
        return centre + np.max(d_shape @ self.vertices.T, axis=1)

    def obb(self) -> tuple[np.ndarray, np.ndarray]:
        """Centre ``(3,)`` and half extents ``(3,)`` of a box around the shape, in the shape frame."""
        if self.kind == "box":
            return np.zeros(3), self.size
        if self.kind == "sphere":
            return np.zeros(3), np.full(3, self.size[0])
        if self.kind in ("cylinder", "capsule"):
            r, h = self.size[0], self.size[1]
            return np.zeros(3), np.array([r, r, h + (r if self.kind == "capsule" else 0.0)])
        lo, hi = self.vertices.min(axis=0), self.vertices.max(axis=0)
        return (lo + hi) / 2, (hi - lo) / 2


@dataclass(frozen=True)
class HandModel:
    """A parallel-jaw hand in its tool frame (metres).

    ``closing_axis`` and ``approach_axis`` ``(3,)`` are unit vectors of the tool frame;
    jaw widths (between the pads) range over ``[min_width, max_width]``. ``pads`` are the
    indices in ``shapes`` of the two finger-tip shapes that touch the object, and
    ``pad_center`` ``(3,)`` is the tool-frame point midway between the pads' contact
    centres: the point a grasp puts at the middle of the object between the contacts.
    Along the approach axis the pads (both of them) span ``pad_span`` ``(lo, hi)`` m and the
    fingers end at ``fingertip`` m (tool-frame coordinates ``approach_axis . x``).
    """

    side: str
    tool_frame: str
    shapes: tuple[HandShape, ...]
    pads: tuple[int, int]
    pad_center: np.ndarray
    closing_axis: np.ndarray
    approach_axis: np.ndarray
    min_width: float
    max_width: float
    pad_span: tuple[float, float]
    fingertip: float

    def contact_offsets(self, count: int, tip_margin: float) -> tuple[np.ndarray, np.ndarray]:
        """``count`` contact positions along the pads: offsets ``(count,)`` m from ``pad_center`` along
        the approach axis, from the pad centre (0) to ``tip_margin`` short of the pads' ends, and the
        depth ``(count,)`` m of each: how far behind the fingertip the contacts lie (deepest first).
        """
        centre = float(self.pad_center @ self.approach_axis)
        reach = max(0.0, self.pad_span[1] - tip_margin - centre)
        offsets = np.linspace(0.0, reach, count) if count > 1 else np.zeros(1)
        return offsets, self.fingertip - (centre + offsets)

    def placements(self, widths: np.ndarray) -> np.ndarray:
        """``T_tool_shape`` ``(N, S, 4, 4)`` of every shape at jaw widths ``(N,)`` (m)."""
        widths = np.asarray(widths, dtype=float).reshape(-1)
        T0 = np.stack([s.T_tool_shape0 for s in self.shapes])
        motion = np.stack([s.motion for s in self.shapes])
        T = np.broadcast_to(T0, (len(widths), *T0.shape)).copy()
        T[:, :, :3, 3] += widths[:, None, None] * motion[None]
        return T

    def tool_from_contacts(self, center_object: np.ndarray, closing_object: np.ndarray,
                           approach_object: np.ndarray, offset: np.ndarray | float = 0.0) -> np.ndarray:
        """``T_object_tool`` ``(N, 4, 4)`` putting ``pad_center + offset * approach_axis`` at ``center_object`` ``(N, 3)``.

        The tool's closing axis goes along ``closing_object`` and its approach axis along
        ``approach_object`` (both ``(N, 3)`` unit vectors, perpendicular, object frame);
        ``offset`` ``(N,)`` m moves the contacts along the pads towards the fingertips.
        """
        y, z = self.closing_axis, self.approach_axis
        R_tool_basis = np.stack([y, z, np.cross(y, z)], axis=1)             # columns in the tool frame
        R_obj_basis = np.stack([closing_object, approach_object, np.cross(closing_object, approach_object)], axis=2)
        T = np.tile(np.eye(4), (len(center_object), 1, 1))
        T[:, :3, :3] = R_obj_basis @ R_tool_basis.T
        T[:, :3, 3] = (center_object - T[:, :3, :3] @ self.pad_center
                       - np.asarray(offset, dtype=float).reshape(-1, 1) * approach_object)
        return T


class HandCollider:
    """Collision queries (coal) between a hand and one part's triangle mesh, both in the part's frame.

    The mesh is a BVH of its triangles: a hand shape counts as colliding when it touches
    or crosses a triangle (a shape wholly inside a closed mesh is not detected; the
    fingers reach the object from outside, so the pads would cross the surface first).

    Two shortcuts leave the verdicts as they are: a finger shape that lies wholly beyond the
    mesh along the closing axis (past the mesh's extent that way, from its convex hull's
    vertices, by more than ``_SEPARATION``) is free without a coal call (a separating plane;
    on a convex part every pad at the clearance is), and coal's ``break_distance`` is 0: it
    only refines a distance lower bound that is not used, and at its default (1 mm) coal
    narrow-phase tests every triangle within 1 mm of a pad (2 ms per pad on 327,680 faces).
    """

    def __init__(self, hand: HandModel, part: Part):
        self.surface = part.trimesh               # the part's: its ray tree is built once, when asked
        self._mesh = part.bvh
        self._set_hand(hand)
        lo, hi = part.vertices.min(axis=0), part.vertices.max(axis=0)
        self._centre, self._radius = (lo + hi) / 2, np.linalg.norm(hi - lo) / 2
        self._hull = np.asarray(part.hull.vertices)
        self._reach = float(np.max(np.linalg.norm(self._hull, axis=1)))
        self._request = coal.CollisionRequest()
        self._request.break_distance = 0.0

    def _set_hand(self, hand: HandModel) -> None:
        self.hand = hand
        self._shapes = [_coal_geometry(s) for s in hand.shapes]
        self._radii = np.array([np.linalg.norm(s.obb()[1]) + np.linalg.norm(s.obb()[0]) for s in hand.shapes])
        # finger shapes and the side of the closing axis they open towards (+1, -1)
        self._sides = np.sign([s.motion @ hand.closing_axis for s in hand.shapes])

    def for_hand(self, hand: HandModel) -> "HandCollider":
        """The same mesh (its BVH, hull and ray tree shared, not rebuilt) against another hand."""
        other = copy.copy(self)
        other._set_hand(hand)
        return other

    def placements(self, T_object_tool: np.ndarray, widths: np.ndarray) -> np.ndarray:
        """``T_object_shape`` ``(N, S, 4, 4)`` of the hand's shapes for grasps ``(N, 4, 4)`` at ``widths`` ``(N,)``."""
        return T_object_tool[:, None] @ self.hand.placements(widths)

    def collides(self, T_object_tool: np.ndarray, widths: np.ndarray) -> np.ndarray:
        """``(N,)`` bool: the hand at ``T_object_tool`` ``(N, 4, 4)``, opened to ``widths`` (m), touches the mesh."""
        T = self.placements(T_object_tool, widths)
        near = np.linalg.norm(T[:, :, :3, 3] - self._centre, axis=2) < self._radius + self._radii
        near &= ~self._beyond(T_object_tool, T)
        hit = np.zeros(len(T), dtype=bool)
        identity = coal.Transform3s()
        for n, s in zip(*np.nonzero(near)):
            if hit[n]:
                continue
            result = coal.CollisionResult()
            hit[n] = coal.collide(self._shapes[s], _transform(T[n, s]), self._mesh, identity,
                                  self._request, result) > 0
        return hit

    def _beyond(self, T_object_tool: np.ndarray, T_object_shape: np.ndarray) -> np.ndarray:
        """``(N, S)`` bool: finger shape ``s`` lies beyond the mesh along its side of the closing axis."""
        out = np.zeros(T_object_shape.shape[:2], dtype=bool)
        fingers = np.flatnonzero(self._sides)
        if not len(fingers) or not len(T_object_tool):
            return out
        closing = T_object_tool[:, :3, :3] @ self.hand.closing_axis                 # (N, 3)
        # one extent per direction rounded to 1e-9 (the candidates of a contact pair, or of a pair of planar
        # clusters, share one), raised by what the rounding can change: |d - d_rounded| * the farthest hull point
        directions, which = np.unique(np.round(closing, 9), axis=0, return_inverse=True)
        which = which.reshape(-1)
        slack = np.linalg.norm(closing - directions[which], axis=1) * self._reach
        extent = _extents(self._hull, directions)[which] + slack[:, None]
        for s in fingers:
            d = self._sides[s] * closing
            inner = -self.hand.shapes[s].support(T_object_shape[:, s], -d)          # the shape's least d . x
            out[:, s] = inner > extent[:, 0 if self._sides[s] > 0 else 1] + _SEPARATION
        return out


def _extents(points: np.ndarray, directions: np.ndarray) -> np.ndarray:
    """``(N, 2)``: ``max d . p`` and ``max -d . p`` over ``points`` ``(P, 3)`` for each of ``directions`` ``(N, 3)``."""
    out = np.empty((len(directions), 2))
    chunk = max(1, 20_000_000 // max(len(points), 1))          # about 160 MB of products at a time
    for start in range(0, len(directions), chunk):
        proj = points @ directions[start:start + chunk].T                            # (P, n)
        out[start:start + chunk, 0] = proj.max(axis=0)
        out[start:start + chunk, 1] = -proj.min(axis=0)
    return out


def _transform(T: np.ndarray) -> coal.Transform3s:
    """A coal transform of a (4, 4) pose."""
    return coal.Transform3s(np.ascontiguousarray(T[:3, :3]), np.ascontiguousarray(T[:3, 3]))


def _coal_geometry(shape: HandShape):
    if shape.kind == "box":
        return coal.Box(*(2 * shape.size))
    if shape.kind == "cylinder":
        return coal.Cylinder(shape.size[0], 2 * shape.size[1])
    if shape.kind == "capsule":
        return coal.Capsule(shape.size[0], 2 * shape.size[1])
    if shape.kind == "sphere":
        return coal.Sphere(shape.size[0])
    return coal_mesh(shape.vertices, shape.faces)

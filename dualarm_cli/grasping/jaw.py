"""The jaw width of a planar grasp measured on the mesh, not on the clusters' fitted planes.

A planar grasp's contacts lie on its two clusters' fitted planes, up to ``plane_distance`` inside the surface of a
curved part, so the width between those planes can be short of where the closing pads stop. Here each pad's face is
laid over the mesh's faces that look at it (the pads' span along the approach axis, their width across it): at a
grid of points of the pad face and at those faces' vertices under it, the surface's height along the closing axis,
less the pad's own stand-off there (a cylinder pad's face curves away from its contact line), gives where that pad
stops. The width is the distance between the two stops; the hand is moved along the closing axis to sit midway.
See docs/grasping.md (Candidates, step 7).
"""

from __future__ import annotations

from typing import TYPE_CHECKING, NamedTuple

import numpy as np

from ..geometry.support import plane_basis

if TYPE_CHECKING:
    from .hand import HandModel

_ALONG, _ACROSS = 15, 33   # grid of the pad face: points along the approach axis, across it (0.5 mm on Baxter's pads)
_DENSE = 4000             # faces of a mesh beyond which its vertices alone sample the surface under a pad


class PadFace(NamedTuple):
    """A pad's face in the tool frame: it spans ``along`` (lo, hi) m on the approach axis and ``half`` m either side
    of the lateral coordinate ``centre`` (lateral axis ``closing x approach``); ``shape`` is the pad's HandShape."""

    along: tuple[float, float]
    centre: float
    half: float
    shape: object

    def grid(self) -> np.ndarray:
        """``(P, 2)`` (approach, lateral) tool-frame coordinates of a grid over the face."""
        a, l = np.meshgrid(np.linspace(*self.along, _ALONG), np.linspace(-self.half, self.half, _ACROSS),
                           indexing="ij")
        return np.stack([a.ravel(), l.ravel() + self.centre], axis=1)

    def stand_off(self, lateral: np.ndarray) -> np.ndarray:
        """How far (m) the face lies back from its contact line at lateral coordinates ``lateral``: a cylinder or
        capsule pad along the approach axis curves away by ``r - sqrt(r^2 - l^2)``; other shapes are flat."""
        l = np.asarray(lateral, float) - self.centre
        if self.shape.kind in ("cylinder", "capsule"):
            r = float(self.shape.size[0])
            return r - np.sqrt(np.clip(r * r - l ** 2, 0.0, None))
        return np.zeros_like(l)


def pad_face(hand: HandModel) -> PadFace:
    """The face of the hand's pads (both alike, mirrored across the closing axis)."""
    shape = hand.shapes[hand.pads[0]]
    lateral = np.cross(hand.closing_axis, hand.approach_axis)
    centre = float(shape.T_tool_shape0[:3, 3] @ lateral)
    half = float(shape.support(shape.T_tool_shape0[None], lateral)[0]) - centre
    return PadFace(tuple(float(x) for x in hand.pad_span), centre, half, shape)


def measure_widths(vertices: np.ndarray, faces: np.ndarray, hand: HandModel, T_object_tool: np.ndarray,
                   width: np.ndarray, contacts: np.ndarray, which: np.ndarray) -> tuple[np.ndarray, ...]:
    """The grasps' tool poses ``(N, 4, 4)``, widths ``(N,)`` and contacts ``(N, 2, 3)`` (``+closing`` pad first) with
    those where ``which`` (N,) bool moved to where their pads stop on the mesh (vertices (V, 3), faces (F, 3),
    object frame); new arrays, the others' rows unchanged."""
    T, width, contacts = T_object_tool.copy(), np.array(width, dtype=float), contacts.copy()
    face = pad_face(hand)
    grid = face.grid()
    lateral_tool = np.cross(hand.closing_axis, hand.approach_axis)
    triangles = np.asarray(vertices, float)[np.asarray(faces)]
    if len(triangles) > _DENSE:
        triangles = np.asarray(vertices, float)[:, None, :]   # a fine mesh: its vertices sample the surface
    for k in np.flatnonzero(which):
        R, origin = T[k, :3, :3], T[k, :3, 3]
        closing, approach, lateral = R @ hand.closing_axis, R @ hand.approach_axis, R @ lateral_tool
        middle = float(contacts[k].mean(axis=0) @ closing)
        stops = [_stop(triangles, face, grid, origin, closing, approach, lateral, side, middle) for side in (1.0, -1.0)]
        hi, lo = stops
        if not (np.isfinite(hi) and np.isfinite(lo)):
            continue
        T[k, :3, 3] += ((hi + lo) / 2.0 - middle) * closing
        contacts[k, 0] += (hi - contacts[k, 0] @ closing) * closing
        contacts[k, 1] += (lo - contacts[k, 1] @ closing) * closing
        width[k] = hi - lo
    return T, width, contacts


def _stop(triangles: np.ndarray, face: PadFace, grid: np.ndarray, origin: np.ndarray, closing: np.ndarray,
          approach: np.ndarray, lateral: np.ndarray, side: float, middle: float) -> float:
    """Where (closing coordinate, m) the pad on ``side`` (+1: the +closing one) stops on ``triangles`` (T, 3, 3), the
    faces it looks at: the farthest surface height along ``side * closing`` on its side of ``middle``, under the pad
    face (its ``grid`` (P, 2) placed by the tool's ``origin`` and axes, and the triangles' vertices under it), each
    less the face's stand-off there; NaN when the pad is over none of them. ``triangles`` (V, 1, 3) are a fine
    mesh's vertices alone (more than ``_DENSE`` faces: they lie closer together than the grid's points)."""
    if not len(triangles):
        return float("nan")
    a = np.einsum("tkj,j->tk", triangles - origin, approach)
    l = np.einsum("tkj,j->tk", triangles - origin, lateral) - face.centre
    h = triangles @ closing                                                        # (T, 3)
    overlaps = ((a.max(axis=1) >= face.along[0]) & (a.min(axis=1) <= face.along[1])
                & (l.max(axis=1) >= -face.half) & (l.min(axis=1) <= face.half))
    under = (a >= face.along[0]) & (a <= face.along[1]) & (np.abs(l) <= face.half) & (side * (h - middle) > 0.0)
    stops = [side * h[under] - face.stand_off(l[under] + face.centre)]             # the vertices under the pad
    if triangles.shape[1] == 3 and overlaps.any():
        points = origin + grid[:, :1] * approach + grid[:, 1:] * lateral
        basis = np.stack(plane_basis(closing), axis=1)                             # (3, 2)
        height = _heights(points @ basis, triangles[overlaps] @ basis, h[overlaps])  # (P, T), NaN off a triangle
        height = np.where(side * (height - middle) > 0.0, side * height, np.nan)    # on the pad's side only
        over = np.isfinite(height).any(axis=1)
        stops.append(np.nanmax(height[over], axis=1) - face.stand_off(grid[over, 1]))  # the surface met first
    stops = np.concatenate(stops)
    return float(side * np.max(stops)) if len(stops) else float("nan")


def _heights(query: np.ndarray, flat: np.ndarray, h: np.ndarray) -> np.ndarray:
    """``(Q, T)``: the closing coordinate (the triangles' corners at ``h`` (T, 3)) of triangle ``t``'s plane over
    in-plane point ``q`` (``query`` (Q, 2)), NaN where ``q`` is outside the triangle's projection ``flat`` (T, 3, 2)."""
    a, b, c = flat[:, 0], flat[:, 1], flat[:, 2]
    v0, v1 = b - a, c - a
    det = v0[:, 0] * v1[:, 1] - v0[:, 1] * v1[:, 0]
    ok = np.abs(det) > 1e-18
    inv = np.where(ok, 1.0 / np.where(ok, det, 1.0), 0.0)
    d = query[:, None, :] - a[None]
    s = (d[..., 0] * v1[:, 1] - d[..., 1] * v1[:, 0]) * inv
    t = (v0[:, 0] * d[..., 1] - v0[:, 1] * d[..., 0]) * inv
    inside = ok & (s >= -1e-9) & (t >= -1e-9) & (s + t <= 1 + 1e-9)
    height = h[:, 0] + s * (h[:, 1] - h[:, 0]) + t * (h[:, 2] - h[:, 0])
    return np.where(inside, height, np.nan)

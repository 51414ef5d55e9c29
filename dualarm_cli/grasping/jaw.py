"""The jaw width of a planar grasp measured on the mesh, not on the clusters' fitted planes.

A planar grasp's contacts lie on its two clusters' fitted planes, up to ``plane_distance`` inside the surface of a
curved part, so the width between those planes can be short of where the closing pads stop. Here each pad's face is
laid over the mesh's faces that look at it (the pads' span along the approach axis, their width across it): at a
grid of points of the pad face and at those faces' vertices under it, the surface's height along the closing axis,
less the pad's own stand-off there (a cylinder pad's face curves away from its contact line), gives where that pad
stops. The width is the distance between the two stops; the hand is moved along the closing axis to sit midway.
Only the faces that can hold the stop are laid under the pad (:class:`_Surface`): a first stop among the vertices
nearest the contact (a KD-tree) bounds it from below, and a face none of whose vertices reaches that high, or that
lies off the pad, cannot beat it; the answer is the same as over every face, at a fraction of the cost on a fine mesh.
See docs/grasping.md (Candidates, step 7).
"""

from __future__ import annotations

from typing import TYPE_CHECKING, NamedTuple

import numpy as np

if TYPE_CHECKING:
    from .hand import HandModel

_ALONG, _ACROSS = 15, 33   # grid of the pad face: points along the approach axis, across it (0.5 mm on Baxter's pads)


class PadFace(NamedTuple):
    """A pad's face in the tool frame: it spans ``along`` (lo, hi) m on the approach axis and ``half`` m either side
    of the lateral coordinate ``centre`` (lateral axis ``closing x approach``); ``shape`` is the pad's HandShape."""

    along: tuple[float, float]
    centre: float
    half: float
    shape: object

    def lattice(self) -> tuple[np.ndarray, np.ndarray]:
        """The grid over the face: its first point and its steps, ``(2,)`` each, (approach, lateral) in the tool
        frame; point ``(i, j)`` (``i < _ALONG``, ``j < _ACROSS``) lies at ``start + (i, j) * step``."""
        start = np.array([self.along[0], self.centre - self.half])
        return start, np.array([self.along[1] - self.along[0], 2.0 * self.half]) / (np.array([_ALONG, _ACROSS]) - 1)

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
    lateral_tool = np.cross(hand.closing_axis, hand.approach_axis)
    vertices = np.asarray(vertices, float)
    surface = _Surface(vertices, np.asarray(faces))
    for k in np.flatnonzero(which):
        R, origin = T[k, :3, :3], T[k, :3, 3]
        axes = np.stack([R @ hand.approach_axis, R @ lateral_tool, R @ hand.closing_axis])   # rows, object frame
        middle = float(contacts[k].mean(axis=0) @ axes[2])
        hi, lo = (surface.stop(face, origin, axes, side, middle, contacts[k, j])
                  for j, side in ((0, 1.0), (1, -1.0)))
        if not (np.isfinite(hi) and np.isfinite(lo)):
            continue
        closing = axes[2]
        T[k, :3, 3] += ((hi + lo) / 2.0 - middle) * closing
        contacts[k, 0] += (hi - contacts[k, 0] @ closing) * closing
        contacts[k, 1] += (lo - contacts[k, 1] @ closing) * closing
        width[k] = hi - lo
    return T, width, contacts


def _under(points: np.ndarray, face: PadFace, origin: np.ndarray, axes: np.ndarray, side: float,
           middle: float) -> np.ndarray:
    """The stops the ``points`` (n, 3) under the pad face on ``side`` of ``middle`` give: their height along
    ``side * closing`` less the face's stand-off over them (m), one per point under the face."""
    a, l = ((points - origin) @ axes[:2].T).T
    h = points @ axes[2]
    under = ((a >= face.along[0]) & (a <= face.along[1]) & (np.abs(l - face.centre) <= face.half)
             & (side * (h - middle) > 0.0))
    return side * h[under] - face.stand_off(l[under])


class _Surface:
    """A mesh's vertices (V, 3) and faces (F, 3), arranged to find the faces a pad can stop on: a KD-tree of the
    vertices (scipy's cKDTree, as trimesh's proximity queries use), the vertices in blocks of ``BLOCK`` neighbours in
    the tree's order with each block's bounding box, each vertex's faces (CSR) and the longest edge."""

    NEAR = 32     # vertices nearest the pad's contact: a first stop, to bound the search with
    BLOCK = 32    # vertices per block

    def __init__(self, vertices: np.ndarray, faces: np.ndarray):
        from scipy.spatial import cKDTree

        self.vertices, self.faces = vertices, faces
        self.tree = cKDTree(vertices)
        order = self.tree.indices
        order = np.concatenate([order, np.full(-len(order) % self.BLOCK, order[-1])])  # the last block padded
        self.blocks = order.reshape(-1, self.BLOCK)
        low, high = vertices[self.blocks].min(axis=1), vertices[self.blocks].max(axis=1)
        self.centre, self.half = (low + high) / 2.0, (high - low) / 2.0
        corners = faces.ravel()
        by_vertex = np.argsort(corners, kind="stable")
        self.face_of = by_vertex // 3                                                 # faces by vertex ...
        self.first = np.searchsorted(corners[by_vertex], np.arange(len(vertices) + 1))   # ... v's from first[v]
        triangles = vertices[faces]
        self.edge = float(np.linalg.norm(triangles - np.roll(triangles, 1, axis=1), axis=2).max(initial=0.0))

    def stop(self, face: PadFace, origin: np.ndarray, axes: np.ndarray, side: float, middle: float,
             contact: np.ndarray) -> float:
        """What :func:`_stop` gives over every face, from the faces that can hold it: a stop ``low`` among the
        vertices nearest ``contact`` bounds the answer from below; a stop (at a vertex or over a face) is at most the
        height along ``side * closing`` of a vertex of its face, and a face over the pad has its vertices within its
        longest edge of the pad's footprint. So only the faces of vertices at least ``low`` high, within the longest
        edge of the footprint, are looked at; they are found among the blocks whose boxes reach there."""
        _, near = self.tree.query(contact, k=min(self.NEAR, len(self.vertices)))
        first = _under(self.vertices[np.atleast_1d(near)], face, origin, axes, side, middle)
        low = float(first.max()) if len(first) else -np.inf
        reach = self.edge
        footprint = np.array([[face.along[0] - reach, face.centre - face.half - reach],
                              [face.along[1] + reach, face.centre + face.half + reach]])
        centre, half = (self.centre - origin) @ axes[:2].T, self.half @ np.abs(axes[:2].T)   # blocks, tool frame
        height = side * (self.centre @ axes[2]) + self.half @ np.abs(axes[2])              # their farthest reach
        keep = np.all((centre + half >= footprint[0]) & (centre - half <= footprint[1]), axis=1) & (height >= low)
        candidates = self.blocks[keep].ravel()
        p = self.vertices[candidates]
        a, l = ((p - origin) @ axes[:2].T).T
        near_pad = candidates[(side * (p @ axes[2]) >= low) & (a >= footprint[0, 0]) & (a <= footprint[1, 0])
                              & (l >= footprint[0, 1]) & (l <= footprint[1, 1])]
        count = self.first[near_pad + 1] - self.first[near_pad]
        at = np.repeat(self.first[near_pad] - np.cumsum(count) + count, count) + np.arange(count.sum())
        faces = self.faces[np.unique(self.face_of[at])]
        return _stop(self.vertices[faces], face, origin, axes, side, middle)


def _stop(triangles: np.ndarray, face: PadFace, origin: np.ndarray, axes: np.ndarray, side: float,
          middle: float) -> float:
    """Where (closing coordinate, m) the pad on ``side`` (+1: the +closing one) stops on ``triangles`` (T, 3, 3), the
    faces it looks at: the farthest surface height along ``side * closing`` on its side of ``middle``, under the pad
    face (the points of its grid (:meth:`PadFace.lattice`) placed by the tool's ``origin`` and ``axes`` (rows:
    approach, lateral, closing) over a triangle, and the triangles' vertices under it), each less the face's stand-off
    there; NaN when the pad is over none of them."""
    stops = [_under(triangles.reshape(-1, 3), face, origin, axes, side, middle)]   # the vertices under the pad
    a, l = np.moveaxis((triangles - origin) @ axes[:2].T, -1, 0)                    # (T, 3) each, tool frame
    h = triangles @ axes[2]                                                         # (T, 3), object frame
    tri, point = _grid_over(face, a, l)
    v0 = np.stack([a[tri, 1] - a[tri, 0], l[tri, 1] - l[tri, 0]], axis=1)
    v1 = np.stack([a[tri, 2] - a[tri, 0], l[tri, 2] - l[tri, 0]], axis=1)
    d = point - np.stack([a[tri, 0], l[tri, 0]], axis=1)
    det = v0[:, 0] * v1[:, 1] - v0[:, 1] * v1[:, 0]
    ok = np.abs(det) > 1e-18
    inv = np.where(ok, 1.0 / np.where(ok, det, 1.0), 0.0)
    s = (d[:, 0] * v1[:, 1] - d[:, 1] * v1[:, 0]) * inv                            # barycentric coordinates
    t = (v0[:, 0] * d[:, 1] - v0[:, 1] * d[:, 0]) * inv
    height = h[tri, 0] + s * (h[tri, 1] - h[tri, 0]) + t * (h[tri, 2] - h[tri, 0])
    over = ok & (s >= -1e-9) & (t >= -1e-9) & (s + t <= 1 + 1e-9) & (side * (height - middle) > 0.0)
    stops.append(side * height[over] - face.stand_off(point[over, 1]))           # the surface under a grid point
    stops = np.concatenate(stops)
    return float(side * np.max(stops)) if len(stops) else float("nan")


def _grid_over(face: PadFace, a: np.ndarray, l: np.ndarray) -> tuple[np.ndarray, np.ndarray]:
    """Every pair of a triangle (corners at approach and lateral coordinates ``a``, ``l`` (T, 3), tool frame) and a
    point of the pad face's grid within the triangle's bounding box: the triangles ``(Q,)`` and the points ``(Q, 2)``
    (approach, lateral). A fine mesh's triangles each hold a grid point or none; a coarse one's, many."""
    start, step = face.lattice()
    size = np.array([_ALONG, _ACROSS])
    low, high = np.stack([a.min(axis=1), l.min(axis=1)], axis=1), np.stack([a.max(axis=1), l.max(axis=1)], axis=1)
    slack = 1e-6 * step                                          # points on a box's edge (and round-off) are in
    first = np.maximum(np.ceil((low - slack - start) / step), 0).astype(np.int64)
    last = np.minimum(np.floor((high + slack - start) / step), size - 1).astype(np.int64)
    n = np.maximum(last - first + 1, 0)                          # (T, 2) grid points per axis in the box
    count = n[:, 0] * n[:, 1]
    tri = np.repeat(np.arange(len(a)), count)
    k = np.arange(count.sum()) - np.repeat(np.cumsum(count) - count, count)
    index = first[tri] + np.stack([k // n[tri, 1], k % n[tri, 1]], axis=1)
    return tri, start + index * step

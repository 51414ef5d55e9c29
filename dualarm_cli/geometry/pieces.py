"""Polygon clipping of triangle pairs: the pieces of one triangle that lie over another, and their gaps.

The primitives of the contact model (:mod:`dualarm_cli.geometry.contact`): batched over ``N``
triangle pairs, pure functions on numpy arrays, one frame for all, metres.
"""

from __future__ import annotations

from typing import NamedTuple

import numpy as np

ROUND_OFF = 1e-7  # m: gaps this close to a bound are on it (float32 STL coordinates are good to ~3e-8 m)
_PRISM_SLACK = ROUND_OFF  # m: the prism over a triangle is widened by this (points on its edges belong to it)


def clip_polygons(poly: np.ndarray, count: np.ndarray, normal: np.ndarray,
                  offset: np.ndarray) -> tuple[np.ndarray, np.ndarray]:
    """The part of each convex polygon where ``normal . x <= offset`` (Sutherland-Hodgman, batched).

    ``poly`` ``(N, K, 3)`` holds ``count`` ``(N,)`` corners each (the rest is padding);
    ``normal`` ``(N, 3)``, ``offset`` ``(N,)``. Returns ``(N, K + 1, 3)`` and the new counts.
    """
    n, k = poly.shape[:2]
    rows = np.arange(n)[:, None]
    slot = np.arange(k)[None, :]
    active = slot < count[:, None]
    nxt = np.where(slot + 1 < count[:, None], slot + 1, 0)                  # the next corner, cyclic
    d = np.einsum("nkj,nj->nk", poly, normal) - offset[:, None]
    dn = d[rows, nxt]
    inside = active & (d <= 0)
    cross = active & (((d < 0) & (dn > 0)) | ((d > 0) & (dn < 0)))
    t = np.where(cross, d / np.where(cross, d - dn, 1.0), 0.0)
    between = poly + t[..., None] * (poly[rows, nxt] - poly)
    # each corner gives itself (if inside) then the crossing on its edge (if any), in order
    candidates = np.stack([poly, between], axis=2).reshape(n, 2 * k, 3)
    keep = np.stack([inside, cross], axis=2).reshape(n, 2 * k)
    order = np.argsort(~keep, axis=1, kind="stable")[:, :k + 1]
    out = np.take_along_axis(candidates, order[..., None], axis=1)
    size = keep.sum(axis=1)
    out[np.arange(k + 1)[None, :] >= size[:, None]] = 0.0
    return out, size


def pieces_over(tri: np.ndarray, base: np.ndarray, base_normal: np.ndarray) -> tuple[np.ndarray, np.ndarray, np.ndarray]:
    """The piece of each triangle ``tri`` (N, 3, 3) over the triangle ``base`` (N, 3, 3) of unit normal ``base_normal`` (N, 3).

    "Over" is inside the prism that ``base`` sweeps along its normal. Returns the pieces
    ``(N, 6, 3)``, their corner counts ``(N,)`` (0: none) and the signed distance ``(N, 6)``
    of each corner to ``base``'s plane (positive on the side its normal points to).
    """
    poly = np.concatenate([tri, np.zeros((len(tri), 3, 3))], axis=1)[:, :3]
    count = np.full(len(tri), 3, dtype=np.int64)
    for i in range(3):
        edge = base[:, (i + 1) % 3] - base[:, i]
        inward = cross_rows(base_normal, edge)
        inward /= np.maximum(np.linalg.norm(inward, axis=1, keepdims=True), 1e-300)
        poly, count = clip_polygons(poly, count, -inward, -np.einsum("nj,nj->n", inward, base[:, i]) + _PRISM_SLACK)
    s = np.einsum("nkj,nj->nk", poly, base_normal) - np.einsum("nj,nj->n", base_normal, base[:, 0])[:, None]
    return poly, count, s


def on_walls(poly: np.ndarray, base: np.ndarray, base_normal: np.ndarray) -> np.ndarray:
    """``(N, K, 3)`` bool: which corners of the pieces ``poly`` (N, K, 3) lie on the prism wall over edge ``i``
    (from vertex ``i`` to ``i + 1``) of their base triangle ``base`` (N, 3, 3) of unit normal ``base_normal``
    (N, 3): over that edge, to the prism's slack."""
    out = np.zeros(poly.shape[:2] + (3,), bool)
    for i in range(3):
        edge = base[:, (i + 1) % 3] - base[:, i]
        inward = cross_rows(base_normal, edge)
        inward /= np.maximum(np.linalg.norm(inward, axis=1, keepdims=True), 1e-300)
        out[..., i] = np.abs(np.einsum("nkj,nj->nk", poly - base[:, None, i], inward)) <= 2.0 * _PRISM_SLACK
    return out


def crease_edges(vertices: np.ndarray, faces: np.ndarray, normals: np.ndarray, angle: float = 0.01) -> np.ndarray:
    """``(F, 3)`` bool: whether edge ``i`` (vertex ``i`` to ``i + 1``) of each face of a mesh (``vertices`` (V, 3),
    ``faces`` (F, 3), unit ``normals`` (F, 3)) is a convex crease: its faces' normals differ by more than ``angle``
    (rad) and each face's third vertex lies behind the other's plane (a rim, a box's edge, a polyhedral edge of a
    tessellated curve; not a flat diagonal, nor a valley: the bottom of a V-groove, an L's inner corner, where
    each face pushes along its own normal), or it is not shared by exactly two faces (an open mesh's border)."""
    faces = np.asarray(faces, dtype=np.int64)
    edges = np.sort(faces[:, [[0, 1], [1, 2], [2, 0]]], axis=2).reshape(-1, 2)
    _, edge, count = np.unique(edges, axis=0, return_inverse=True, return_counts=True)
    edge = edge.reshape(-1)
    order = np.argsort(edge, kind="stable")
    crease = count[edge] != 2
    two = order[count[edge[order]] == 2].reshape(-1, 2)   # the two occurrences of each edge of two faces
    face_a, face_b = two[:, 0] // 3, two[:, 1] // 3
    dot = np.einsum("nj,nj->n", normals[face_a], normals[face_b])
    vertices = np.asarray(vertices, dtype=float)
    third_b = vertices[faces[face_b, (two[:, 1] % 3 + 2) % 3]]          # face b's vertex off the shared edge
    on_edge = vertices[faces[face_a, two[:, 0] % 3]]
    convex = np.einsum("nj,nj->n", normals[face_a], third_b - on_edge) < 0.0
    bent = (dot < np.cos(angle)) & convex
    crease[two[:, 0]] |= bent
    crease[two[:, 1]] |= bent
    return crease.reshape(-1, 3)


def cross_rows(u: np.ndarray, v: np.ndarray) -> np.ndarray:
    """Row-wise cross products of ``(N, 3)`` arrays (np.cross without its axis handling, which costs here)."""
    return np.stack([u[:, 1] * v[:, 2] - u[:, 2] * v[:, 1], u[:, 2] * v[:, 0] - u[:, 0] * v[:, 2],
                     u[:, 0] * v[:, 1] - u[:, 1] * v[:, 0]], axis=1)



def vertex_faces(faces: np.ndarray, n_vertices: int) -> np.ndarray:
    """``(V, k)``: the faces around each vertex of a mesh with ``faces`` (F, 3), padded with -1 (trimesh's
    ``Trimesh.vertex_faces``, without importing trimesh at start-up)."""
    flat = np.asarray(faces, dtype=np.int64).ravel()
    count = np.bincount(flat, minlength=n_vertices)
    order = np.argsort(flat, kind="stable")
    out = np.full((n_vertices, max(int(count.max(initial=0)), 1)), -1, dtype=np.int64)
    out[flat[order], np.arange(len(flat)) - np.repeat(np.cumsum(count) - count, count)] = order // 3
    return out


def triangle_normals(triangles: np.ndarray) -> np.ndarray:
    """Unit normals ``(N, 3)`` of counter-clockwise triangles ``(N, 3, 3)`` (zero for a degenerate one)."""
    n = cross_rows(triangles[:, 1] - triangles[:, 0], triangles[:, 2] - triangles[:, 0])
    return n / np.maximum(np.linalg.norm(n, axis=1, keepdims=True), 1e-300)



def is_corner_of(poly: np.ndarray, tri: np.ndarray) -> np.ndarray:
    """``(N, K)`` bool: which corners of the pieces ``poly`` (N, K, 3) are vertices of their triangles ``tri`` (N, 3, 3)."""
    return np.min(np.linalg.norm(poly[:, :, None, :] - tri[:, None, :, :], axis=3), axis=2) <= 1e-12


def corners_behind(tri: np.ndarray, base: np.ndarray, base_normal: np.ndarray, margin: float) -> np.ndarray:
    """The distinct corners ``(P, 3)`` of triangles ``tri`` (N, 3, 3) that lie more than ``margin`` behind the
    plane of ``base`` (N, 3, 3) (unit normals ``base_normal`` (N, 3)) and inside the prism over it."""
    corners = tri.reshape(-1, 3)
    pair = np.repeat(np.arange(len(tri)), 3)
    b, n = base[pair], base_normal[pair]
    behind = np.einsum("nj,nj->n", corners - b[:, 0], n) < -margin
    for i in range(3):
        inward = cross_rows(n, b[:, (i + 1) % 3] - b[:, i])
        behind &= np.einsum("nj,nj->n", corners - b[:, i], inward) >= -_PRISM_SLACK * np.linalg.norm(inward, axis=1)
    return np.unique(corners[behind], axis=0)


class Pieces(NamedTuple):
    """Clipped pieces of one fixture's triangle pairs: ``poly`` (N, 6, 3) with ``count`` (N,) corners and their
    signed gaps ``s`` (N, 6), ``vertex`` (N, 6) where a corner is a vertex of its triangle; ``push`` (N, 6, 3)
    the force direction on the object at each corner (the base face's normal, or the clipped face's where the
    corner lies on a crease of the base: a rim pushes along the face it touches); ``fixture`` index, fixture
    triangle ``face`` (N,), smallest ``gap``. (``push`` None where only the gap is asked: ``Fixtures.sinks``.)"""

    poly: np.ndarray
    count: np.ndarray
    s: np.ndarray
    vertex: np.ndarray
    push: np.ndarray | None
    fixture: int
    face: np.ndarray
    gap: float

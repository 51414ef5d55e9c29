"""Closest points on triangles, batched (points ``(P, 3)`` against triangles ``(T, 3, 3)``), and resting contacts. Metres."""

from __future__ import annotations

import numpy as np


def closest_points(points: np.ndarray, triangles: np.ndarray, chunk: int = 4096) -> tuple[np.ndarray, np.ndarray]:
    """For each point, the distance (P,) to the nearest triangle and that triangle's index (P,).

    Exact point-triangle distance (the vertex, edge and face regions of each triangle);
    ``chunk`` points are compared with all triangles at once to bound memory.
    """
    points = np.asarray(points, dtype=float).reshape(-1, 3)
    triangles = np.asarray(triangles, dtype=float).reshape(-1, 3, 3)
    if len(triangles) == 0:
        return np.full(len(points), np.inf), np.full(len(points), -1)
    dist, index = np.empty(len(points)), np.empty(len(points), dtype=np.int64)
    for i in range(0, len(points), chunk):
        d = np.linalg.norm(points[i:i + chunk, None, :] - _closest(points[i:i + chunk], triangles), axis=2)
        index[i:i + chunk] = np.argmin(d, axis=1)
        dist[i:i + chunk] = d[np.arange(len(d)), index[i:i + chunk]]
    return dist, index


def _closest(p: np.ndarray, tri: np.ndarray) -> np.ndarray:
    """Closest points ``(P, T, 3)`` of triangles ``tri`` (T, 3, 3) to points ``p`` (P, 3) (Ericson, 5.1.5)."""
    a, b, c = (tri[None, :, k, :] for k in range(3))
    p = p[:, None, :]
    ab, ac, ap = b - a, c - a, p - a
    d1, d2 = _dot(ab, ap), _dot(ac, ap)
    bp, cp = p - b, p - c
    d3, d4 = _dot(ab, bp), _dot(ac, bp)
    d5, d6 = _dot(ab, cp), _dot(ac, cp)
    va = d3 * d6 - d5 * d4
    vb = d5 * d2 - d1 * d6
    vc = d1 * d4 - d3 * d2
    denom = va + vb + vc
    safe = np.where(np.abs(denom) > 1e-300, denom, 1.0)
    v, w = vb / safe, vc / safe
    out = a + ab * v[..., None] + ac * w[..., None]                     # face region
    regions = [
        ((vc <= 0) & (d1 >= 0) & (d3 <= 0), a + ab * _ratio(d1, d1 - d3)),                      # edge ab
        ((vb <= 0) & (d2 >= 0) & (d6 <= 0), a + ac * _ratio(d2, d2 - d6)),                      # edge ac
        ((va <= 0) & (d4 - d3 >= 0) & (d5 - d6 >= 0),
         b + (c - b) * _ratio(d4 - d3, (d4 - d3) + (d5 - d6))),                                 # edge bc
        ((d1 <= 0) & (d2 <= 0), np.broadcast_to(a, out.shape)),                                 # vertex a
        ((d3 >= 0) & (d4 <= d3), np.broadcast_to(b, out.shape)),                                # vertex b
        ((d6 >= 0) & (d5 <= d6), np.broadcast_to(c, out.shape)),                                # vertex c
    ]
    for mask, value in regions:   # later regions win, as in the sequential algorithm's early returns
        out = np.where(mask[..., None], value, out)
    return out


def _dot(u: np.ndarray, v: np.ndarray) -> np.ndarray:
    return np.einsum("...i,...i->...", u, v)


def _ratio(num: np.ndarray, den: np.ndarray) -> np.ndarray:
    return (num / np.where(np.abs(den) > 1e-300, den, 1.0))[..., None]


def resting_contacts(vertices: np.ndarray, faces: np.ndarray, supports: list[tuple[np.ndarray, np.ndarray]],
                     tolerance: float) -> tuple[np.ndarray, np.ndarray]:
    """Contacts of a body (``vertices`` (V, 3), ``faces`` (F, 3)) resting on ``supports`` [(vertices, faces), ...].

    All in one frame. Body vertices within ``tolerance`` (m) of a support triangle push
    along that triangle's normal; support vertices within ``tolerance`` of a body triangle
    (a rim, an edge) push against that triangle's normal (outward normals, counter-clockwise
    faces). Returns points ``(P, 3)`` and unit normals ``(P, 3)``: where and in which
    direction the supports can push the body.
    """
    body = vertices[faces]
    body_normals = _normals(body)
    points, normals = [np.zeros((0, 3))], [np.zeros((0, 3))]
    for support_vertices, support_faces in supports:
        support = support_vertices[support_faces]
        d, tri = closest_points(vertices, support)
        near = d <= tolerance
        points.append(vertices[near])
        normals.append(_normals(support[tri[near]]))
        d, tri = closest_points(support_vertices, body)
        near = d <= tolerance
        points.append(support_vertices[near])
        normals.append(-body_normals[tri[near]])
    return np.vstack(points), np.vstack(normals)


def _normals(triangles: np.ndarray) -> np.ndarray:
    n = np.cross(triangles[:, 1] - triangles[:, 0], triangles[:, 2] - triangles[:, 0])
    return n / np.maximum(np.linalg.norm(n, axis=1, keepdims=True), 1e-300)

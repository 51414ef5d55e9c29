"""A fixture as a grid of lower bounds on the distance to its triangles, queried by sphere in the screen.

The grid (fixture frame, spacing ``s``, the mesh's box padded by ``pad``) holds at each node ``n``
``D(n) = min(cap, d_samples(n) - delta) <= d(n)``, where ``d`` is the distance to the mesh's triangles
and ``d_samples`` the distance to the vertices of the mesh subdivided to a covering radius ``delta``
(:func:`~dualarm_cli.robot.spheres.mesh_samples`: every point of a triangle within ``delta`` of one,
so ``d >= d_samples - delta``). The distance is 1-Lipschitz, so at any point ``p`` and any node ``n``,
``d(p) >= D(n) - |p - n|``; also ``d(p) >=`` the distance from ``p`` to the triangles' bounding box.
The screen takes the larger of the two bounds at the node nearest ``p``: a sphere of radius ``r``
with that bound ``>= r + margin`` is at least ``margin`` from every triangle of the fixture (coal
treats a mesh as its triangles, so a sphere inside a closed fixture is free for coal too).
Fields are cached in the spheres' cache folder, keyed by the mesh and the parameters.
"""

from __future__ import annotations

import hashlib
import os
from dataclasses import dataclass

import numpy as np

from .spheres import cache_dir, mesh_samples

SPACING = 0.01        # m between nodes
PAD = 0.10            # m around the mesh's box; also the cap of the stored bounds
DELTA = 0.003         # m: covering radius of the samples the node distances are measured to
FIELD_VERSION = 1
FIELD_UNIT = 0.0005   # m: the screen's kernel reads a field's bounds as whole units of this (one byte each, rounded
#                       down, at most 255 units: still lower bounds; a quarter of float32's memory, so fewer cache misses)
FIELD_ROW = 29        # floats of a field in the screen's kernel: T_field_world's rotation (9) and translation (3),
#                       origin (3), spacing, lo (3), hi (3), the grid's largest value, the world box around its box
#                       (lo (3), hi (3)) (screen.pack_model)


@dataclass(frozen=True)
class DistanceField:
    """Lower bounds ``values`` (nx, ny, nz) float32 at nodes ``origin + spacing * (i, j, k)``; ``lo``, ``hi`` (3,) the
    triangles' bounding box; all in the fixture's frame, metres."""

    origin: np.ndarray
    spacing: float
    values: np.ndarray
    lo: np.ndarray
    hi: np.ndarray

    def bound(self, p: np.ndarray) -> np.ndarray:
        """Lower bounds ``(M,)`` on the distance from points ``p`` (M, 3) (fixture frame) to the triangles (the kernel's
        rule, vectorised in numpy: for tests and the bench)."""
        p = np.atleast_2d(p)
        shape = np.array(self.values.shape)
        i = np.clip(np.rint((p - self.origin) / self.spacing), 0, shape - 1).astype(np.int64)
        node = self.origin + self.spacing * i
        grid = self.values[i[:, 0], i[:, 1], i[:, 2]] - np.linalg.norm(p - node, axis=1)
        box = np.linalg.norm(np.maximum(0.0, np.maximum(self.lo - p, p - self.hi)), axis=1)
        return np.maximum(grid, box)


def fit_field(vertices: np.ndarray, faces: np.ndarray, spacing: float = SPACING, pad: float = PAD,
              delta: float = DELTA) -> DistanceField:
    """The :class:`DistanceField` of a triangle mesh (its own frame)."""
    from scipy.spatial import cKDTree

    vertices = np.asarray(vertices, dtype=float)
    samples, cover = mesh_samples(vertices, faces, delta)
    tree = cKDTree(samples, balanced_tree=False, compact_nodes=False)   # 7x faster queries on meshes' samples
    return _field(vertices.min(axis=0), vertices.max(axis=0),
                  lambda nodes: tree.query(nodes, distance_upper_bound=pad + cover)[0] - cover, spacing, pad)


def solid_field(project, half_extent: np.ndarray, spacing: float = SPACING, pad: float = PAD) -> DistanceField:
    """The :class:`DistanceField` of a convex solid centred on its frame (``project``: points (M, 3) -> their closest
    points of the solid, as :func:`~dualarm_cli.robot.spheres._projection`): exact distances at the nodes."""
    h = np.asarray(half_extent, dtype=float)
    return _field(-h, h, lambda nodes: np.linalg.norm(nodes - project(nodes), axis=1), spacing, pad)


def _field(lo: np.ndarray, hi: np.ndarray, lower, spacing: float, pad: float) -> DistanceField:
    """Nodes over the box ``lo..hi`` padded by ``pad``, valued by ``lower`` (nodes (M, 3) -> lower bounds (M,))."""
    origin = lo - pad
    shape = np.ceil((hi - lo + 2 * pad) / spacing).astype(np.int64) + 1
    axes = [origin[a] + spacing * np.arange(shape[a]) for a in range(3)]
    nodes = np.stack(np.meshgrid(*axes, indexing="ij"), axis=-1).reshape(-1, 3)
    exact = np.minimum(np.maximum(lower(nodes), 0.0), pad)           # inf (beyond the query's bound) -> the cap
    values = exact.astype(np.float32)
    values = np.where(values > exact, np.nextafter(values, np.float32(-np.inf)), values)   # float32 rounded down
    return DistanceField(origin=origin, spacing=float(spacing), values=values.reshape(tuple(shape)), lo=np.asarray(lo),
                         hi=np.asarray(hi))


def geometry_field(geometry) -> DistanceField | None:
    """The :class:`DistanceField` of a coal geometry in its own frame (a mesh's triangles, a primitive's solid), or
    None for a kind not handled."""
    import coal

    from .spheres import _half_extent, _projection, mesh_arrays

    if isinstance(geometry, coal.BVHModelBase):
        return cached_field(*mesh_arrays(geometry))
    project = _projection(geometry)
    if project is None:
        return None
    h = _half_extent(geometry)
    key = f"{type(geometry).__name__} {h.tobytes().hex()} {getattr(geometry, 'radius', 0.0)!r}"
    return _cached(key.encode(), lambda: solid_field(project, h))


def cached_field(vertices: np.ndarray, faces: np.ndarray) -> DistanceField:
    """:func:`fit_field` of a mesh, from the cache folder when it was fitted before."""
    vertices = np.ascontiguousarray(vertices, dtype=float)
    faces = np.ascontiguousarray(faces, dtype=np.int64)
    return _cached(vertices.tobytes() + faces.tobytes(), lambda: fit_field(vertices, faces))


def _cached(content: bytes, fit) -> DistanceField:
    """The field of ``content`` (bytes naming the shape) from the cache folder, else ``fit()`` stored there."""
    h = hashlib.sha256(f"field v{FIELD_VERSION} {SPACING} {PAD} {DELTA}".encode())
    h.update(content)
    path = cache_dir() / f"field-{h.hexdigest()[:20]}.npz"
    if path.exists():
        try:
            with np.load(path) as z:
                return DistanceField(origin=z["origin"], spacing=float(z["spacing"]), values=z["values"],
                                     lo=z["lo"], hi=z["hi"])
        except (OSError, ValueError, KeyError):
            pass
    field = fit()
    try:
        path.parent.mkdir(parents=True, exist_ok=True)
        tmp = path.with_suffix(f".tmp{os.getpid()}.npz")
        np.savez(tmp, origin=field.origin, spacing=field.spacing, values=field.values, lo=field.lo, hi=field.hi)
        os.replace(tmp, path)
    except OSError:
        pass
    return field


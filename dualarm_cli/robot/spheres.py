"""Conservative sphere models of collision geometries, fitted from the geometry itself, cached on disk.

A geometry's spheres contain every point coal counts as the geometry: the whole solid of a
primitive (box, cylinder, capsule, sphere: coal treats them as solids) and the triangles of a
mesh (coal treats a mesh as its surface). The fit:

1. **Samples with a proven covering radius** ``delta``: every point of the geometry lies within
   ``delta`` of a sample. A primitive: the nodes of a cubic grid of spacing ``2 delta / sqrt(3)``
   within ``delta`` of the solid, each projected onto the solid (projection onto a convex set moves
   no point farther from a point of the set, so a point of the solid is within ``delta`` of the
   projection of its nearest node). A mesh: the vertices of its triangles subdivided until no edge
   is longer than ``L`` (``trimesh.remesh.subdivide_to_size``); every point of a triangle is within
   ``L / sqrt(3)`` of one of its vertices (an acute triangle's farthest point is its circumcentre,
   at ``L / (2 sin C) <= L / sqrt(3)``; an obtuse one's is on an edge, at most ``L / 2``), so
   ``delta`` is the largest edge found divided by sqrt(3).
2. **Centres** by k-means (scipy, seeded) on the samples, more centres until no sphere is wider
   than the shape's second extent asks.
3. **Radii**: each sample goes to its nearest centre; a sphere's radius is its farthest sample
   plus ``delta``. A point of the geometry is within ``delta`` of a sample, which is ``delta``
   inside its sphere: the point is in the sphere. Spheres are thus inflated by the sampling's
   covering radius (the dense random surface samples of the tests check the same thing
   independently).

A geometry of another kind (a convex hull, a height field...) gets no spheres: the screen then
never decides its pairs (coal does). The fit of a robot is cached in a small ``.npz`` keyed by a
hash of its collision geometry and the fit's parameters (:func:`cache_dir`).
"""

from __future__ import annotations

import hashlib
import os
from dataclasses import dataclass
from pathlib import Path

import coal
import numpy as np

FIT_VERSION = 1
DELTA = 0.003          # m: the covering radius of the samples (primitives; a mesh's is its subdivision's)
MAX_SPHERES = 48       # per geometry
_FIT_POINTS = 6000     # samples k-means sees (all of them set the radii)


@dataclass(frozen=True)
class Spheres:
    """Spheres of geometries in their parent frames, struct-of-arrays: sphere ``i`` of geometry ``g`` is
    ``start[g] <= i < start[g + 1]``, centre ``centre[i]`` (3,) m, ``radius[i]`` m; ``bound_centre[g]``,
    ``bound_radius[g]`` a sphere containing them all; ``delta[g]`` the samples' covering radius (m);
    ``fitted[g]`` False for a geometry of a kind the fit does not know (no spheres)."""

    centre: np.ndarray        # (S, 3)
    radius: np.ndarray        # (S,)
    start: np.ndarray         # (G + 1,) int64
    bound_centre: np.ndarray  # (G, 3)
    bound_radius: np.ndarray  # (G,)
    delta: np.ndarray         # (G,)
    fitted: np.ndarray        # (G,) bool

    def of(self, g: int) -> tuple[np.ndarray, np.ndarray]:
        """Centres (K, 3) and radii (K,) of geometry ``g``."""
        s = slice(self.start[g], self.start[g + 1])
        return self.centre[s], self.radius[s]

    def save(self, path: Path) -> None:
        tmp = path.with_suffix(f".tmp{os.getpid()}.npz")
        np.savez(tmp, **{k: getattr(self, k) for k in self.__dataclass_fields__})
        os.replace(tmp, path)

    @classmethod
    def load(cls, path: Path) -> "Spheres":
        with np.load(path) as z:
            return cls(**{k: z[k] for k in cls.__dataclass_fields__})


def geometry_samples(geometry, placement: np.ndarray, delta: float = DELTA) -> tuple[np.ndarray, float] | None:
    """Points ``(M, 3)`` in the parent frame (``placement`` (4, 4) puts the shape there) with every point of the
    shape within the returned covering radius of one of them; None for a kind of geometry not handled."""
    local = _local_samples(geometry, delta)
    if local is None:
        return None
    points, cover = local
    return points @ placement[:3, :3].T + placement[:3, 3], cover


def mesh_arrays(geometry) -> tuple[np.ndarray, np.ndarray]:
    """Vertices (V, 3) and triangles (F, 3) of a coal mesh."""
    vertices = np.array(geometry.vertices(), dtype=float)
    faces = np.array([[t[0], t[1], t[2]] for t in (geometry.tri_indices(i) for i in range(geometry.num_tris))],
                     dtype=np.int64).reshape(-1, 3)
    return vertices, faces


def _local_samples(geometry, delta: float) -> tuple[np.ndarray, float] | None:
    if isinstance(geometry, coal.BVHModelBase):
        return mesh_samples(*mesh_arrays(geometry), delta)
    project = _projection(geometry)
    if project is None:
        return None
    return solid_samples(project, _half_extent(geometry), delta), delta


def mesh_samples(vertices: np.ndarray, faces: np.ndarray, delta: float) -> tuple[np.ndarray, float]:
    """The vertices of a triangle mesh subdivided to edges of at most ``delta * sqrt(3)``, and their covering radius
    of the triangles (the longest edge left over sqrt(3): see the module doc)."""
    import trimesh

    v, f = trimesh.remesh.subdivide_to_size(np.asarray(vertices, float), np.asarray(faces, np.int64),
                                            max_edge=delta * np.sqrt(3.0), max_iter=20)
    used = np.unique(f)
    edges = np.concatenate([v[f[:, 1]] - v[f[:, 0]], v[f[:, 2]] - v[f[:, 1]], v[f[:, 0]] - v[f[:, 2]]])
    longest = float(np.sqrt((edges ** 2).sum(axis=1).max())) if len(f) else 0.0
    return v[used], longest / np.sqrt(3.0)


def solid_samples(project, half_extent: np.ndarray, delta: float) -> np.ndarray:
    """Grid nodes of spacing ``2 delta / sqrt(3)`` within ``delta`` of a convex solid (``project``: points (M, 3) ->
    their closest points of the solid), projected onto it: every point of the solid is within ``delta`` of one."""
    g = 2.0 * delta / np.sqrt(3.0)
    axes = [np.arange(-(np.floor(h / g) + 1), np.floor(h / g) + 2) * g for h in half_extent]
    nodes = np.stack(np.meshgrid(*axes, indexing="ij"), axis=-1).reshape(-1, 3)
    near = project(nodes)
    keep = np.linalg.norm(nodes - near, axis=1) <= delta
    return np.unique(near[keep], axis=0)


def _half_extent(geometry) -> np.ndarray:
    if isinstance(geometry, coal.Box):
        return np.asarray(geometry.halfSide, dtype=float)
    if isinstance(geometry, coal.Sphere):
        return np.full(3, geometry.radius)
    r, h = geometry.radius, geometry.halfLength
    return np.array([r, r, h + (r if isinstance(geometry, coal.Capsule) else 0.0)])


def _projection(geometry):
    """The closest point of a convex primitive (its own frame, coal's conventions: axes along z), vectorised."""
    if isinstance(geometry, coal.Box):
        h = np.asarray(geometry.halfSide, dtype=float)
        return lambda p: np.clip(p, -h, h)
    if isinstance(geometry, coal.Sphere):
        r = geometry.radius
        return lambda p: p * np.minimum(1.0, r / np.maximum(np.linalg.norm(p, axis=1), 1e-300))[:, None]
    if isinstance(geometry, coal.Cylinder):
        r, h = geometry.radius, geometry.halfLength

        def cylinder(p):
            rho = np.linalg.norm(p[:, :2], axis=1)
            s = np.minimum(1.0, r / np.maximum(rho, 1e-300))
            return np.column_stack([p[:, 0] * s, p[:, 1] * s, np.clip(p[:, 2], -h, h)])
        return cylinder
    if isinstance(geometry, coal.Capsule):
        r, h = geometry.radius, geometry.halfLength

        def capsule(p):
            axis = np.zeros_like(p)
            axis[:, 2] = np.clip(p[:, 2], -h, h)
            v = p - axis
            n = np.linalg.norm(v, axis=1)
            return axis + v * np.minimum(1.0, r / np.maximum(n, 1e-300))[:, None]
        return capsule
    return None


def fit_spheres(points: np.ndarray, delta: float, seed: int = 0) -> tuple[np.ndarray, np.ndarray]:
    """Centres (K, 3) and radii (K,) whose union holds every point within ``delta`` of ``points`` (M, 3).

    k-means centres; K grows until no sphere's radius exceeds the target (0.6 of the points' second principal
    extent, within 2..8 cm) or ``MAX_SPHERES``. Each radius is the farthest point nearest its centre plus ``delta``.
    """
    from scipy.cluster.vq import kmeans2
    from scipy.spatial import cKDTree

    points = np.asarray(points, dtype=float)
    rng = np.random.default_rng(seed)
    sample = points[rng.choice(len(points), _FIT_POINTS, replace=False)] if len(points) > _FIT_POINTS else points
    centred = sample - sample.mean(axis=0)
    axes = np.linalg.svd(centred, full_matrices=False)[2] if len(sample) > 2 else np.eye(3)
    extent = np.sort(np.ptp(centred @ axes.T, axis=0))[::-1] if len(sample) > 1 else np.zeros(3)
    target = float(np.clip(0.6 * extent[1], 0.02, 0.08))
    k = int(np.clip(np.ceil(extent[0] / (1.5 * target)), 1, MAX_SPHERES))
    while True:
        k = min(k, len(np.unique(sample, axis=0)))
        if k <= 1:
            centres = (points.min(axis=0) + points.max(axis=0))[None] / 2
        else:
            centres = kmeans2(sample, k, minit="++", seed=np.random.default_rng(seed), iter=20)[0]
        near, which = cKDTree(centres).query(points)
        radius = np.zeros(len(centres))
        np.maximum.at(radius, which, near)
        used = np.unique(which)
        centres, radius = centres[used], radius[used] + delta
        if radius.max() <= target + delta or k >= MAX_SPHERES or k >= len(sample):
            return centres, radius
        k = min(MAX_SPHERES, int(np.ceil(k * 1.5)))


def bounding_sphere(centres: np.ndarray, radii: np.ndarray) -> tuple[np.ndarray, float]:
    """A sphere containing the spheres ``centres`` (K, 3), ``radii`` (K,): centred on their boxes' middle."""
    lo, hi = (centres - radii[:, None]).min(axis=0), (centres + radii[:, None]).max(axis=0)
    c = (lo + hi) / 2
    return c, float((np.linalg.norm(centres - c, axis=1) + radii).max())


def pack(per_geometry: list[tuple[np.ndarray, np.ndarray, float] | None]) -> Spheres:
    """One :class:`Spheres` record of each geometry's (centres, radii, delta), None for a geometry without spheres."""
    starts, centres, radii, bc, br, deltas, fitted = [0], [], [], [], [], [], []
    for item in per_geometry:
        if item is None:
            starts.append(starts[-1])
            bc.append(np.zeros(3))
            br.append(np.inf)
            deltas.append(0.0)
            fitted.append(False)
            continue
        c, r, d = item
        centres.append(c)
        radii.append(r)
        starts.append(starts[-1] + len(r))
        b_c, b_r = bounding_sphere(c, r)
        bc.append(b_c)
        br.append(b_r)
        deltas.append(d)
        fitted.append(True)
    return Spheres(centre=np.concatenate(centres) if centres else np.zeros((0, 3)),
                   radius=np.concatenate(radii) if radii else np.zeros(0), start=np.array(starts, np.int64),
                   bound_centre=np.array(bc).reshape(-1, 3), bound_radius=np.array(br, float),
                   delta=np.array(deltas, float), fitted=np.array(fitted, bool))


def fit_geometries(objects, delta: float = DELTA) -> Spheres:
    """The :class:`Spheres` of pinocchio ``GeometryObject`` s, each in its parent joint's frame."""
    items = []
    for obj in objects:
        placement = np.asarray(obj.placement.homogeneous, dtype=float)
        geometry = obj.geometry
        if isinstance(geometry, coal.Sphere):       # a sphere is its own model
            items.append((placement[None, :3, 3].copy(), np.array([geometry.radius]), 0.0))
            continue
        found = geometry_samples(geometry, placement, delta)
        if found is None or not len(found[0]):
            items.append(None)
            continue
        points, cover = found
        centres, radii = fit_spheres(points, cover)
        items.append((centres, radii, cover))
    return pack(items)


def geometry_hash(objects, extra: str = "") -> str:
    """A hex digest of the shapes, placements and parent joints of pinocchio ``GeometryObject`` s and the fit's
    parameters: the cache key of their spheres."""
    h = hashlib.sha256(f"spheres v{FIT_VERSION} delta {DELTA} max {MAX_SPHERES} {extra}".encode())
    for obj in objects:
        g = obj.geometry
        h.update(f"{obj.name}|{obj.parentJoint}|{type(g).__name__}".encode())
        h.update(np.asarray(obj.placement.homogeneous, dtype=float).tobytes())
        if isinstance(g, coal.BVHModelBase):
            for array in mesh_arrays(g):
                h.update(array.tobytes())
        else:
            for name in ("halfSide", "radius", "halfLength"):
                if hasattr(g, name):
                    h.update(np.asarray(getattr(g, name), dtype=float).tobytes())
    return h.hexdigest()


def cache_dir() -> Path:
    """Where fitted models are kept: ``$DUALARM_CACHE``, else ``$XDG_CACHE_HOME/dualarm``, else ``~/.cache/dualarm``."""
    if os.environ.get("DUALARM_CACHE"):
        return Path(os.environ["DUALARM_CACHE"])
    base = os.environ.get("XDG_CACHE_HOME") or Path.home() / ".cache"
    return Path(base) / "dualarm"


def cached_spheres(objects, name: str) -> tuple[Spheres, Path]:
    """The :class:`Spheres` of ``objects`` from the cache (fitted and stored there when missing) and its file."""
    path = cache_dir() / f"spheres-{name}-{geometry_hash(objects)[:20]}.npz"
    if path.exists():
        try:
            return Spheres.load(path), path
        except (OSError, ValueError, KeyError):
            pass                                   # a damaged file: fit again and replace it
    spheres = fit_geometries(objects)
    try:
        path.parent.mkdir(parents=True, exist_ok=True)
        spheres.save(path)
    except OSError:
        pass                                       # a read-only cache: the fit serves this process only
    return spheres, path

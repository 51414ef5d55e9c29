"""Convex decomposition of the part's and the fixtures' meshes (coacd), computed once and cached by content.

MuJoCo collides a mesh geom as its convex hull, so a concave fixture (a tray) or part (an L-bracket) is
given as the union of convex pieces. ``coacd`` is run once per mesh; the pieces are stored in a
content-addressed file ``<cache>/coacd/<sha256>.npz`` (the hash covers the vertices, the faces, the
threshold and coacd's version), under ``$DUALARM_CACHE`` or ``~/.cache/dualarm``. A mesh that is already
convex (its volume that of its hull) is its own hull and skips coacd.
"""

from __future__ import annotations

import hashlib
import importlib.metadata
import os
from pathlib import Path

import numpy as np
import trimesh

THRESHOLD = 0.02   # coacd's concavity bound, a fraction of the mesh's bounding-box diagonal


def cache_dir() -> Path:
    """The cache folder: ``$DUALARM_CACHE`` or ``~/.cache/dualarm``."""
    return Path(os.environ.get("DUALARM_CACHE") or Path.home() / ".cache" / "dualarm")


def mesh_key(vertices: np.ndarray, faces: np.ndarray, threshold: float = THRESHOLD) -> str:
    """SHA-256 of what decides a decomposition: the mesh's arrays, the threshold, coacd's version."""
    digest = hashlib.sha256()
    digest.update(np.ascontiguousarray(vertices, dtype=np.float64).tobytes())
    digest.update(np.ascontiguousarray(faces, dtype=np.int64).tobytes())
    digest.update(f"{threshold!r} coacd {importlib.metadata.version('coacd')}".encode())
    return digest.hexdigest()


def convex_pieces(vertices: np.ndarray, faces: np.ndarray, threshold: float = THRESHOLD) -> list[np.ndarray]:
    """The vertices ``(V_i, 3)`` of each convex piece of a mesh (its frame, m), from the cache or by coacd."""
    vertices = np.asarray(vertices, float)
    faces = np.asarray(faces, np.int64)
    mesh = trimesh.Trimesh(vertices, faces, process=False)
    hull = mesh.convex_hull
    if mesh.is_watertight and abs(mesh.volume) >= 0.999 * hull.volume:
        return [np.asarray(hull.vertices, float)]
    path = cache_dir() / "coacd" / f"{mesh_key(vertices, faces, threshold)}.npz"
    if path.is_file():
        with np.load(path) as stored:
            return np.split(stored["vertices"], stored["offsets"][1:-1])
    import coacd

    coacd.set_log_level("error")
    parts = coacd.run_coacd(coacd.Mesh(vertices, faces), threshold=threshold, seed=0)
    pieces = [np.asarray(v, float) for v, _ in parts]
    offsets = np.cumsum([0] + [len(p) for p in pieces])
    path.parent.mkdir(parents=True, exist_ok=True)
    tmp = path.with_name(f"{path.stem}.{os.getpid()}.tmp.npz")
    np.savez(tmp, vertices=np.vstack(pieces), offsets=offsets)
    os.replace(tmp, path)
    return pieces

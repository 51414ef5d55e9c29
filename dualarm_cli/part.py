"""The part: one rigid body's triangle mesh and mass, and what is derived from it, each computed once.

A :class:`Part` is what a build reads from a mesh file (:func:`dualarm_cli.io.meshes.load_mesh`)
and what a database holds (:class:`dualarm_cli.db.hdf5.Database` ``.mesh``): an object to pick
or a fixture. Its convex hull, its coal BVH and its trimesh view are computed when first asked
(a command that needs none of them pays nothing) and then shared by every user: the hull by the
centre of mass of an open mesh, the rests of the regrasp set and the hand's separating planes;
the BVH and the ray tree by the grasp filter of both hands. This module is also the one place
that turns a triangle mesh into a coal BVH (:func:`coal_mesh`).
"""

from __future__ import annotations

from dataclasses import dataclass, field, fields, replace
from functools import cached_property
from pathlib import Path
from typing import TYPE_CHECKING

import numpy as np

if TYPE_CHECKING:
    import coal
    import trimesh

_DERIVED = ("hull", "bvh", "trimesh")   # the cached views: carried over by Part.but, never pickled


def coal_mesh(vertices: np.ndarray, faces: np.ndarray) -> coal.BVHModelOBBRSS:
    """A coal BVH of the triangle mesh ``vertices (V, 3)`` m, ``faces (F, 3)``, in the mesh's own frame."""
    import coal  # imported here: reading a plan pays nothing for it (start-up)

    bvh = coal.BVHModelOBBRSS()
    bvh.beginModel(len(faces), len(vertices))
    bvh.addVertices(np.ascontiguousarray(vertices, dtype=float))
    bvh.addTriangles(np.ascontiguousarray(faces, dtype=np.int64))
    bvh.endModel()
    return bvh


def convex_hull(vertices: np.ndarray) -> trimesh.Trimesh:
    """trimesh's convex hull ``(H vertices, faces outward)`` of the points ``vertices (V, 3)`` m."""
    import trimesh

    return trimesh.convex.convex_hull(np.asarray(vertices, dtype=np.float64))


@dataclass(frozen=True)
class MeshSource:
    """Where a part's mesh came from: the file ``path``, its ``sha256``, the ``scale`` applied (the mesh is
    in metres after it), whether it is ``watertight``, its ``volume`` m^3 (of the hull when it is open; 0
    for a flat mesh), where its centre of mass comes from (``com_source``: ``mesh``, ``convex_hull`` or
    ``surface``) and the ``notes`` for the user (what loading repaired)."""

    path: Path
    sha256: str
    scale: float
    watertight: bool
    volume: float
    com_source: str
    notes: tuple[str, ...] = ()


@dataclass(frozen=True, eq=False)
class Part:
    """A rigid body in its own frame: ``vertices`` ``(V, 3)`` float64 m, ``faces`` ``(F, 3)`` int64 (outward
    winding), ``mass`` kg and centre of mass ``com`` ``(3,)`` m of the solid (meaningful for objects;
    a fixture's database records mass 0). ``source``: the mesh file it was loaded from (None when read
    from a database, whose attributes record the source).

    The derived views (``hull``, ``bvh``, ``trimesh``) are computed on first use and kept.
    """

    vertices: np.ndarray
    faces: np.ndarray
    mass: float
    com: np.ndarray
    source: MeshSource | None = field(default=None)

    @cached_property
    def hull(self) -> trimesh.Trimesh:
        """The convex hull (:func:`convex_hull` of the vertices), computed once."""
        return convex_hull(self.vertices)

    @cached_property
    def bvh(self) -> coal.BVHModelOBBRSS:
        """The coal BVH of the triangles (:func:`coal_mesh`), computed once."""
        return coal_mesh(self.vertices, self.faces)

    @cached_property
    def trimesh(self) -> trimesh.Trimesh:
        """A trimesh view of the mesh (no processing; its ray tree is built once, when first asked)."""
        import trimesh

        return trimesh.Trimesh(self.vertices, self.faces, process=False)

    def but(self, **changes) -> Part:
        """The same mesh with other ``mass``, ``com`` or ``source``, its derived views shared, not recomputed."""
        assert not {"vertices", "faces"} & changes.keys(), "a new mesh is a new Part"
        other = replace(self, **changes)
        other.__dict__.update({k: v for k, v in self.__dict__.items() if k in _DERIVED})
        return other

    def __getstate__(self) -> dict:
        """The fields only: the derived views are rebuilt where needed (a coal BVH does not pickle)."""
        return {f.name: getattr(self, f.name) for f in fields(self)}

    def __setstate__(self, state: dict) -> None:
        self.__dict__.update(state)

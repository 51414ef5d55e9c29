"""Loading and validating meshes (units, watertightness, NaN, emptiness)."""

from __future__ import annotations

import hashlib
from dataclasses import dataclass, field
from pathlib import Path

from typing import TYPE_CHECKING

import numpy as np

from ..errors import InputError
from ..params import MeshParams

if TYPE_CHECKING:
    import trimesh

_DEGENERATE_HEIGHT = 1e-9   # m: a triangle no taller than this over its longest edge has no area (a scanner's slivers)


@dataclass(frozen=True)
class MeshData:
    """A validated triangle mesh in metres, in its own frame.

    ``vertices`` is ``(V, 3)`` float64 (after ``scale``), ``faces`` ``(F, 3)`` int64 with
    outward winding. ``com`` is the centre of mass ``(3,)`` of a uniform solid, from the
    mesh itself when it is watertight, else from its convex hull (``com_source`` says
    which). ``volume`` in m^3. ``notes`` are warnings meant for the user.
    """

    path: Path
    sha256: str
    scale: float
    vertices: np.ndarray
    faces: np.ndarray
    watertight: bool
    volume: float
    com: np.ndarray
    com_source: str
    notes: tuple[str, ...] = field(default=())

    def trimesh(self) -> trimesh.Trimesh:
        """A trimesh view of this mesh (no processing)."""
        import trimesh

        return trimesh.Trimesh(self.vertices, self.faces, process=False)


def file_sha256(path: Path) -> str:
    """SHA-256 hex digest of a file's bytes."""
    digest = hashlib.sha256()
    with open(path, "rb") as fh:
        for block in iter(lambda: fh.read(1 << 20), b""):
            digest.update(block)
    return digest.hexdigest()


def check_readable_file(path: Path, what: str) -> Path:
    """``path`` resolved, or an InputError naming ``what`` if it is missing, a directory or unreadable."""
    path = Path(path)
    if not path.exists():
        raise InputError(f"{what} {path}: no such file; check the path")
    if path.is_dir():
        raise InputError(f"{what} {path}: is a directory; give a file")
    try:
        with open(path, "rb"):
            pass
    except OSError as exc:
        raise InputError(f"{what} {path}: cannot be read ({exc.strerror}); check its permissions") from None
    return path.resolve()


def load_mesh(path: Path | str, scale: float = 1.0, what: str = "mesh",
              max_extent: float | None = None, params: MeshParams = MeshParams(), solid: bool = False) -> MeshData:
    """Load, scale and validate a mesh file that trimesh reads (STL, OBJ, PLY, OFF, GLB, DAE).

    Raises :class:`InputError` for a missing, unreadable, empty or non-finite mesh, and
    for one whose largest extent after scaling lies outside
    ``[params.min_extent, max_extent]`` (units probably wrong: the message suggests
    ``--scale``). ``max_extent`` defaults to ``params.max_object_extent``. Duplicate faces
    are dropped and inverted or inconsistent windings turned outwards (with a note).
    ``solid`` (an object to pick): also an InputError for a mesh that encloses no volume
    (flat, a single triangle) and for one of several separate parts or of parts that cross
    each other (see :func:`check_one_solid`); a closed shell inside another is a cavity.
    A flat mesh that need not be solid (a fixture) gets volume 0 and the area centroid as
    its centre; nothing here is ever NaN.
    """
    import trimesh  # imported here: reading a database or a plan pays nothing for it (start-up)

    path = check_readable_file(Path(path), what)
    if not np.isfinite(scale) or scale <= 0:
        raise InputError(f"--scale {scale}: must be a positive finite number")
    if max_extent is None:
        max_extent = params.max_object_extent
    try:
        loaded = trimesh.load(str(path), force="mesh", process=False)
    except Exception as exc:  # trimesh raises many types for unreadable files
        raise InputError(f"{what} {path}: cannot be read as a mesh ({type(exc).__name__}: {exc}); "
                         "give an STL, OBJ, PLY, OFF, GLB or DAE file") from None
    if not isinstance(loaded, trimesh.Trimesh) or len(loaded.faces) == 0:
        raise InputError(f"{what} {path}: holds no triangles; give a mesh with at least one face")
    vertices = np.asarray(loaded.vertices, dtype=np.float64)
    if not np.all(np.isfinite(vertices)):
        raise InputError(f"{what} {path}: has NaN or infinite vertex coordinates; repair the mesh")
    mesh = trimesh.Trimesh(vertices * scale, np.asarray(loaded.faces, dtype=np.int64), process=True,
                           merge_tex=True, merge_norm=True)
    mesh.remove_unreferenced_vertices()
    if len(mesh.faces) == 0:
        raise InputError(f"{what} {path}: all its triangles are degenerate; repair the mesh")
    notes = []
    unique = mesh.unique_faces()
    if not unique.all():
        mesh.update_faces(unique)
        mesh.remove_unreferenced_vertices()
        notes.append(f"{what} {path}: {int((~unique).sum())} duplicate faces were dropped")
    proper = mesh.nondegenerate_faces(height=_DEGENERATE_HEIGHT)
    if not proper.all():
        if not proper.any():
            raise InputError(f"{what} {path}: all its triangles are degenerate; repair the mesh")
        mesh.update_faces(proper)
        mesh.remove_unreferenced_vertices()
        notes.append(f"{what} {path}: {int((~proper).sum())} zero-area faces (a repeated corner or three corners "
                     "in a line) were dropped")
    flat = _is_flat(mesh.vertices)
    if solid and flat:
        raise InputError(f"{what} {path}: encloses no volume (all its {len(mesh.vertices)} points lie in one plane, "
                         "as a single triangle or a sheet does), so it has no mass to pick; give a closed solid")
    extent = float(np.max(mesh.extents))
    if extent > max_extent or extent < params.min_extent:
        raise InputError(
            f"{what} {path}: largest extent is {extent:.4g} m after --scale {scale:g}, outside "
            f"[{params.min_extent:g}, {max_extent:g}] m; the units are probably wrong: "
            f"pass --scale (for example --scale 0.001 for a mesh in millimetres)")
    if not mesh.is_winding_consistent:
        trimesh.repair.fix_winding(mesh)
        notes.append(f"{what} {path}: its faces were wound inconsistently; they were re-oriented")
    watertight = bool(mesh.is_watertight)
    if watertight and mesh.volume < 0:
        mesh.invert()
        notes.append(f"{what} {path}: its normals pointed inwards; the faces were turned outwards")
    if solid:
        check_one_solid(mesh, f"{what} {path}")
    if flat:
        area = mesh.area_faces
        com, volume, com_source = (mesh.triangles_center * area[:, None]).sum(axis=0) / area.sum(), 0.0, "surface"
    elif watertight and mesh.volume > 0:
        com, volume, com_source = np.asarray(mesh.center_mass, dtype=float), float(mesh.volume), "mesh"
    else:
        hull = mesh.convex_hull
        com, volume, com_source = np.asarray(hull.center_mass, dtype=float), float(hull.volume), "convex_hull"
        notes.append(f"{what} {path} is not watertight: its volume and centre of mass are computed "
                     "from its convex hull")
    return MeshData(path=path, sha256=file_sha256(path), scale=float(scale),
                    vertices=np.ascontiguousarray(mesh.vertices, dtype=np.float64),
                    faces=np.ascontiguousarray(mesh.faces, dtype=np.int64),
                    watertight=watertight, volume=volume, com=com, com_source=com_source,
                    notes=tuple(notes))


def _is_flat(points: np.ndarray) -> bool:
    """Whether ``points`` ``(P, 3)`` lie in one plane (or on a line) to round-off: they enclose no volume."""
    centred = points - points.mean(axis=0)
    if len(points) < 4:
        return True
    singular = np.linalg.svd(centred, compute_uv=False)
    return bool(singular[2] <= 1e-9 * singular[0])


def check_one_solid(mesh: trimesh.Trimesh, what: str, max_parts: int = 16) -> None:
    """InputError unless the closed mesh is one solid: one outer shell, plus shells wholly inside it (cavities).

    Parts are the edge-connected pieces of the surface. A part partly inside another one
    crosses it (a union of overlapping solids that was never merged: its volume and centre
    of mass would count the overlap twice); a part inside none but the first are separate
    bodies that cannot be picked as one. A mesh that is not closed is judged by its hull
    and passes. A cavity's shell is turned to face into the cavity.
    """
    import trimesh

    labels = trimesh.graph.connected_component_labels(mesh.face_adjacency, node_count=len(mesh.faces))
    count = int(labels.max()) + 1 if len(labels) else 0
    if count <= 1 or not mesh.is_watertight:
        return
    if count > max_parts:
        raise InputError(f"{what}: consists of {count} separate pieces, not one solid; give one part per file "
                         "(remove the loose pieces)")
    parts = [mesh.submesh([np.flatnonzero(labels == k)], append=True) for k in range(count)]
    for part in parts:
        if part.volume < 0:
            part.invert()
    inside = np.zeros(count, bool)
    for a in range(count):
        for b in range(count):
            if a == b:
                continue
            within = parts[b].contains(parts[a].vertices)
            if within.all():
                inside[a] = True
            elif within.any():
                raise InputError(f"{what}: two of its {count} parts cross each other (overlapping solids "
                                 "that were never merged into one surface), so its volume and centre of mass are "
                                 "unknown; join them with a boolean union")
    if (~inside).sum() > 1:
        raise InputError(f"{what}: consists of {int((~inside).sum())} separate parts, not one solid; give one part "
                         "per file")
    faces = mesh.faces.copy()
    for k in np.flatnonzero(inside):
        mine = labels == k
        if trimesh.Trimesh(mesh.vertices, faces[mine], process=False).volume > 0:
            faces[mine] = faces[mine][:, ::-1]
    mesh.faces = faces

"""Loading and validating meshes (units, watertightness, NaN, emptiness) into a :class:`~dualarm_cli.part.Part`."""

from __future__ import annotations

import hashlib
from pathlib import Path
from typing import TYPE_CHECKING

import numpy as np

from ..errors import InputError
from ..params import MeshParams
from ..part import MeshSource, Part
from .files import check_readable_file
from .solids import one_solid

if TYPE_CHECKING:
    import trimesh

_DEGENERATE_HEIGHT = 1e-9   # m: a triangle no taller than this over its longest edge has no area (a scanner's slivers)


def file_sha256(path: Path) -> str:
    """SHA-256 hex digest of a file's bytes."""
    digest = hashlib.sha256()
    with open(path, "rb") as fh:
        for block in iter(lambda: fh.read(1 << 20), b""):
            digest.update(block)
    return digest.hexdigest()


def load_mesh(path: Path | str, scale: float = 1.0, what: str = "mesh",
              max_extent: float | None = None, params: MeshParams = MeshParams(), solid: bool = False) -> Part:
    """Load, scale and validate a mesh file that trimesh reads (STL, OBJ, PLY, OFF, GLB, DAE): a :class:`Part`.

    Raises :class:`InputError` for a missing, unreadable, empty or non-finite mesh, and
    for one whose largest extent after scaling lies outside
    ``[params.min_extent, max_extent]`` (units probably wrong: the message suggests
    ``--scale``). ``max_extent`` defaults to ``params.max_object_extent``. Duplicate faces
    are dropped and inverted or inconsistent windings turned outwards (with a note).
    ``solid`` (an object to pick): also an InputError for a mesh that encloses no volume
    (flat, a single triangle) and for one of several separate parts (shells apart); shells that
    overlap or touch are joined by a boolean union (with a note), a closed shell inside another
    is a cavity (see :func:`dualarm_cli.io.solids.one_solid`).
    The part's centre of mass is the uniform solid's, from the mesh when it is watertight,
    else from its convex hull; its mass the volume times ``params.default_density``. A flat
    mesh that need not be solid (a fixture) gets volume 0 and the area centroid as its
    centre; nothing here is ever NaN. ``source`` records the file, the scale and the notes.
    """
    path = check_readable_file(Path(path), what)
    if not np.isfinite(scale) or scale <= 0:
        raise InputError(f"--scale {scale}: must be a positive finite number")
    where = f"{what} {path}"
    mesh, notes = _read_scaled(path, scale, where)
    flat = _is_flat(mesh.vertices)
    if solid and flat:
        raise InputError(f"{where}: encloses no volume (all its {len(mesh.vertices)} points lie in one plane, "
                         "as a single triangle or a sheet does), so it has no mass to pick; give a closed solid")
    extent = float(np.max(mesh.extents))
    max_extent = params.max_object_extent if max_extent is None else max_extent
    if extent > max_extent or extent < params.min_extent:
        raise InputError(
            f"{where}: largest extent is {extent:.4g} m after --scale {scale:g}, outside "
            f"[{params.min_extent:g}, {max_extent:g}] m; the units are probably wrong: "
            f"pass --scale (for example --scale 0.001 for a mesh in millimetres)")
    watertight = _orient_outwards(mesh, where, notes)
    if solid:
        mesh, joined = one_solid(mesh, where)
        notes += [joined] if joined else []
    vertices = np.ascontiguousarray(mesh.vertices, dtype=np.float64)
    part = Part(vertices, np.ascontiguousarray(mesh.faces, dtype=np.int64), 0.0, np.zeros(3))
    com, volume, com_source = _mass_properties(mesh, part, flat, watertight)
    if com_source == "convex_hull":
        notes.append(f"{where} is not watertight: its volume and centre of mass are computed from its convex hull")
    source = MeshSource(path=path, sha256=file_sha256(path), scale=float(scale), watertight=watertight,
                        volume=volume, com_source=com_source, notes=tuple(notes))
    return part.but(mass=volume * params.default_density, com=com, source=source)


def _read_scaled(path: Path, scale: float, where: str) -> tuple[trimesh.Trimesh, list[str]]:
    """The mesh file scaled to metres, merged, without unreferenced vertices, duplicate and degenerate faces;
    and the notes of what was dropped."""
    import trimesh  # imported here: reading a database or a plan pays nothing for it (start-up)

    try:
        loaded = trimesh.load(str(path), force="mesh", process=False)
    except Exception as exc:  # trimesh raises many types for unreadable files
        raise InputError(f"{where}: cannot be read as a mesh ({type(exc).__name__}: {exc}); "
                         "give an STL, OBJ, PLY, OFF, GLB or DAE file") from None
    if not isinstance(loaded, trimesh.Trimesh) or len(loaded.faces) == 0:
        raise InputError(f"{where}: holds no triangles; give a mesh with at least one face")
    vertices = np.asarray(loaded.vertices, dtype=np.float64)
    if not np.all(np.isfinite(vertices)):
        raise InputError(f"{where}: has NaN or infinite vertex coordinates; repair the mesh")
    mesh = trimesh.Trimesh(vertices * scale, np.asarray(loaded.faces, dtype=np.int64), process=True,
                           merge_tex=True, merge_norm=True)
    mesh.remove_unreferenced_vertices()
    if len(mesh.faces) == 0:
        raise InputError(f"{where}: all its triangles are degenerate; repair the mesh")
    notes = []
    unique = mesh.unique_faces()
    if not unique.all():
        mesh.update_faces(unique)
        mesh.remove_unreferenced_vertices()
        notes.append(f"{where}: {int((~unique).sum())} duplicate faces were dropped")
    proper = mesh.nondegenerate_faces(height=_DEGENERATE_HEIGHT)
    if not proper.all():
        if not proper.any():
            raise InputError(f"{where}: all its triangles are degenerate; repair the mesh")
        mesh.update_faces(proper)
        mesh.remove_unreferenced_vertices()
        notes.append(f"{where}: {int((~proper).sum())} zero-area faces (a repeated corner or three corners "
                     "in a line) were dropped")
    return mesh, notes


def _orient_outwards(mesh: trimesh.Trimesh, where: str, notes: list[str]) -> bool:
    """Wind ``mesh``'s faces consistently and, when it is closed, outwards (in place, with a note each);
    whether it is watertight."""
    import trimesh

    if not mesh.is_winding_consistent:
        trimesh.repair.fix_winding(mesh)
        notes.append(f"{where}: its faces were wound inconsistently; they were re-oriented")
    watertight = bool(mesh.is_watertight)
    if watertight and mesh.volume < 0:
        mesh.invert()
        notes.append(f"{where}: its normals pointed inwards; the faces were turned outwards")
    return watertight


def _mass_properties(mesh: trimesh.Trimesh, part: Part, flat: bool, watertight: bool) -> tuple[np.ndarray, float, str]:
    """Centre of mass ``(3,)`` m, volume m^3 and its source of a uniform solid: the area centroid of a flat
    ``mesh`` (volume 0), the mesh's own when it is closed, else ``part``'s convex hull's."""
    if flat:
        area = mesh.area_faces
        return (mesh.triangles_center * area[:, None]).sum(axis=0) / area.sum(), 0.0, "surface"
    if watertight and mesh.volume > 0:
        return np.asarray(mesh.center_mass, dtype=float), float(mesh.volume), "mesh"
    return np.asarray(part.hull.center_mass, dtype=float), float(part.hull.volume), "convex_hull"


def _is_flat(points: np.ndarray) -> bool:
    """Whether ``points`` ``(P, 3)`` lie in one plane (or on a line) to round-off: they enclose no volume."""
    centred = points - points.mean(axis=0)
    if len(points) < 4:
        return True
    singular = np.linalg.svd(centred, compute_uv=False)
    return bool(singular[2] <= 1e-9 * singular[0])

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
              max_extent: float | None = None, params: MeshParams = MeshParams()) -> MeshData:
    """Load, scale and validate a mesh file that trimesh reads (STL, OBJ, PLY, OFF, GLB, DAE).

    Raises :class:`InputError` for a missing, unreadable, empty or non-finite mesh, and
    for one whose largest extent after scaling lies outside
    ``[params.min_extent, max_extent]`` (units probably wrong: the message suggests
    ``--scale``). ``max_extent`` defaults to ``params.max_object_extent``.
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
    extent = float(np.max(mesh.extents))
    if extent > max_extent or extent < params.min_extent:
        raise InputError(
            f"{what} {path}: largest extent is {extent:.4g} m after --scale {scale:g}, outside "
            f"[{params.min_extent:g}, {max_extent:g}] m; the units are probably wrong: "
            f"pass --scale (for example --scale 0.001 for a mesh in millimetres)")
    notes = []
    if not mesh.is_winding_consistent:
        trimesh.repair.fix_winding(mesh)
        notes.append(f"{what} {path}: its faces were wound inconsistently; they were re-oriented")
    watertight = bool(mesh.is_watertight)
    if watertight and mesh.volume < 0:
        mesh.invert()
    if watertight and mesh.volume > 0:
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

"""Writing and reading databases with h5py; atomic writes, checked reads.

A database opens with plain ``h5py``; the layout is in ``docs/database.md``.
"""

from __future__ import annotations

from dataclasses import dataclass, field
from pathlib import Path
from typing import Any

import h5py
import numpy as np

from ..errors import InputError
from ..geometry.clusters import Clusters
from ..grasping.candidates import GraspSet
from ..io.files import atomic_output
from ..io.meshes import check_readable_file, file_sha256
from ..io.robotfile import SIDES, RobotSpec
from ..part import Part
from . import schema
from .regrasp import Reachability, RegraspSet
from .validate import data_digest, read_attrs, read_checked, read_contents


@dataclass(frozen=True)
class Database:
    """An object or environment database in memory.

    ``attrs`` holds the root attributes: ``schema_version``, ``kind``, the source mesh's
    path, scale and SHA-256, the robot's name, path and SHA-256 (object databases), every
    build parameter (``<group>.<name>``) and ``dualarm_version``. ``path`` is where it was
    read from (None before it is written). ``mesh`` is the part or fixture as used (after
    ``--scale``, in its own frame; an environment's mass is 0). Object databases also hold ``grasps`` (the
    grasp databases DG_r, DG_l by side) and ``regrasp`` (the regrasp set DP).
    """

    kind: str
    attrs: dict[str, Any]
    mesh: Part
    clusters: Clusters
    grasps: dict[str, GraspSet] | None = None
    regrasp: RegraspSet | None = None
    path: Path | None = field(default=None, compare=False)

    @property
    def pad_friction(self) -> float:
        """The finger pads' Coulomb coefficient the grasps were built with (``grasp.pad_friction``; object databases)."""
        return float(self.attrs["grasp.pad_friction"])


def write_database(path: Path | str, db: Database) -> Path:
    """Write ``db`` to ``path`` atomically: a temporary file in the same folder, then a rename.

    An interrupted write (Ctrl-C, kill, full disk) leaves the old file or none.
    """
    with atomic_output(path, "--out") as tmp:
        with h5py.File(tmp, "w") as f:
            _write(f, db)
            f.attrs[schema.DIGEST_ATTR] = data_digest(read_contents(f, "--out"))
    return Path(path).resolve()


def _check_finite(db: Database) -> None:
    """AssertionError (a bug: exit 3) if any number the database would hold is NaN."""
    arrays = {"/mesh/vertices": db.mesh.vertices, "/mesh mass": db.mesh.mass, "/mesh com": db.mesh.com,
              **{f"/clusters/{k}": v for k, v in zip(Clusters._fields, db.clusters)},
              **{f"attribute {k}": v for k, v in db.attrs.items() if not isinstance(v, str)}}
    if db.grasps is not None:
        arrays.update({f"/grasps/{side}/{k}": v for side in SIDES for k, v in zip(GraspSet._fields, db.grasps[side])})
    if db.regrasp is not None:
        arrays.update({"/regrasp/handover/T_world_object": db.regrasp.T_world_object,
                       "/regrasp/rest/T_plane_object": db.regrasp.T_plane_object,
                       "/regrasp/rest/margin": db.regrasp.rest_margin,
                       **{f"/regrasp/handover/{side}/q": db.regrasp.reach[side].q for side in SIDES}})
    for name, value in arrays.items():
        value = np.asarray(value)
        assert not (value.dtype.kind == "f" and np.isnan(value).any()), f"NaN in the database's {name}"


def _write(f: h5py.File, db: Database) -> None:
    _check_finite(db)
    for key, value in db.attrs.items():
        f.attrs[key] = value
    f.attrs["schema_version"] = schema.SCHEMA_VERSION
    f.attrs["kind"] = db.kind
    f.create_dataset(schema.MESH_VERTICES, data=np.asarray(db.mesh.vertices, dtype=np.float64))
    f.create_dataset(schema.MESH_FACES, data=np.asarray(db.mesh.faces, dtype=np.int64))
    f["/mesh"].attrs["mass"] = float(db.mesh.mass)
    f["/mesh"].attrs["com"] = np.asarray(db.mesh.com, dtype=np.float64)
    group = f.create_group(schema.CLUSTERS_GROUP)
    for name, value in zip(Clusters._fields, db.clusters):
        group.create_dataset(name, data=np.asarray(value))
    if db.grasps is not None:
        for side in SIDES:
            group = f.create_group(f"{schema.GRASPS_GROUP}/{side}")
            for name, value in zip(GraspSet._fields, db.grasps[side]):
                group.create_dataset(name, data=np.asarray(value))
    if db.regrasp is not None:
        _write_regrasp(f, db.regrasp)


def _write_regrasp(f: h5py.File, dp: RegraspSet) -> None:
    f.create_dataset(schema.HANDOVER_POSES, data=np.asarray(dp.T_world_object, dtype=np.float64))
    for side in SIDES:
        group = f.create_group(schema.HANDOVER_REACH.format(side=side))
        group.create_dataset("indptr", data=np.asarray(dp.reach[side].indptr, dtype=np.int64))
        group.create_dataset("grasp", data=np.asarray(dp.reach[side].grasp, dtype=np.int64))
        group.create_dataset("q", data=np.asarray(dp.reach[side].q, dtype=np.float64))
        f.create_dataset(schema.REST_FREE.format(side=side), data=np.asarray(dp.rest_free[side], dtype=np.uint8))
    f.create_dataset(schema.HANDS_FREE, data=np.asarray(dp.hands_free, dtype=np.uint8))
    f[schema.HANDS_FREE].attrs["n_left"] = int(dp.n_left)
    f.create_dataset(schema.REST_POSES, data=np.asarray(dp.T_plane_object, dtype=np.float64))
    f.create_dataset(schema.REST_MARGIN, data=np.asarray(dp.rest_margin, dtype=np.float64))


def _regrasp(a: dict[str, np.ndarray]) -> RegraspSet:
    reach = {side: Reachability(**{k: a[f"{schema.HANDOVER_REACH.format(side=side)}/{k}"] for k in ("indptr", "grasp", "q")})
             for side in SIDES}
    return RegraspSet(T_world_object=a[schema.HANDOVER_POSES], reach=reach, hands_free=a[schema.HANDS_FREE],
                      n_left=int(a[f"{schema.HANDS_FREE}@n_left"]), T_plane_object=a[schema.REST_POSES],
                      rest_margin=a[schema.REST_MARGIN],
                      rest_free={side: a[schema.REST_FREE.format(side=side)] for side in SIDES})


def read_database(path: Path | str, kind: str | None, robot: RobotSpec | None = None,
                  what: str | None = None) -> Database:
    """Read and check a database: of ``kind`` (None: either), of this schema, intact, and current.

    Current means: built for ``robot`` (when given and the database is an object one)
    and from a mesh file that, if it still exists, is unchanged. ``what`` names the
    input in error messages (default ``--object-db`` / ``--env-db``).
    """
    what = what or {"object": "--object-db", "environment": "--env-db"}.get(kind, "database")
    path = check_readable_file(Path(path), what)
    if not h5py.is_hdf5(path):
        raise InputError(f"{what} {path}: not an HDF5 file; build a database with `dualarm build-db`")
    try:
        f = h5py.File(path, "r")
    except OSError as exc:
        raise InputError(f"{what} {path}: unreadable HDF5 file ({exc}); rebuild it with `dualarm build-db`") from None
    with f:
        root = read_attrs(f, "/", f"{what} {path}")
        attrs = plain_attrs(root)
        found_kind = attrs.get("kind")
        if "schema_version" not in attrs or found_kind not in schema.KINDS:
            raise InputError(f"{what} {path}: not a dualarm database; build one with `dualarm build-db`")
        if attrs["schema_version"] != schema.SCHEMA_VERSION:
            raise InputError(f"{what} {path}: built with database schema {attrs['schema_version']}, this dualarm "
                             f"reads schema {schema.SCHEMA_VERSION}; rebuild it with `dualarm build-db`")
        if kind is not None and found_kind != kind:
            flag = "--object" if kind == "object" else "--environment"
            raise InputError(f"{what} {path}: is an {found_kind} database, but an {kind} database is needed "
                             f"here; build one with `dualarm build-db {flag} MESH ...`")
        contents = read_contents(f, f"{what} {path}", root)
    arrays = read_checked(contents, found_kind, f"{what} {path}")
    if data_digest(contents) != attrs.get(schema.DIGEST_ATTR):
        raise InputError(f"{what} {path}: its data do not match its recorded hash {schema.DIGEST_ATTR} "
                         "(altered or corrupt); rebuild it with `dualarm build-db`")
    mesh = Part(vertices=arrays[schema.MESH_VERTICES], faces=arrays[schema.MESH_FACES],
                mass=float(arrays["/mesh@mass"]), com=arrays["/mesh@com"])
    clusters = Clusters(*(arrays[f"{schema.CLUSTERS_GROUP}/{name}"] for name in Clusters._fields))
    grasps = regrasp = None
    if found_kind == "object":
        grasps = {side: GraspSet(*(arrays[f"{schema.GRASPS_GROUP}/{side}/{name}"] for name in GraspSet._fields))
                  for side in SIDES}
        regrasp = _regrasp(arrays)
    _check_current(path, attrs, robot, what)
    return Database(kind=found_kind, attrs=attrs, mesh=mesh, clusters=clusters, grasps=grasps, regrasp=regrasp,
                    path=path)


def _check_current(path: Path, attrs: dict, robot: RobotSpec | None, what: str) -> None:
    source = Path(str(attrs.get("mesh_path", "")))
    if source.is_file() and file_sha256(source) != attrs.get("mesh_sha256"):
        raise InputError(f"{what} {path}: mesh {source} has changed since the database was built; "
                         "rebuild it with `dualarm build-db`")
    if robot is not None and attrs["kind"] == "object" and attrs.get("robot_sha256") != robot.sha256:
        raise InputError(f"{what} {path}: built for robot {attrs.get('robot_name')!r} "
                         f"({attrs.get('robot_path')}), not for {robot.name!r} ({robot.path}) as it is now; "
                         f"rebuild it with `dualarm build-db --robot {robot.name}`")


def plain_attrs(attrs) -> dict[str, Any]:
    """HDF5 attributes (or a dict of attribute values) as plain Python values, to compare with what a build records."""
    return {k: _plain(v) for k, v in attrs.items()}


def _plain(value: Any) -> Any:
    """HDF5 attribute values as plain Python values (str, int, float, list)."""
    if isinstance(value, bytes):
        return value.decode()
    if isinstance(value, np.ndarray):
        return value.tolist()
    if isinstance(value, np.generic):
        return value.item()
    if isinstance(value, tuple):
        return list(value)
    return value

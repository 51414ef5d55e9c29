"""Offline builds: object and environment databases in memory, from validated inputs.

The CLI loads the inputs (io), calls one of these, and writes the result (db).
"""

from __future__ import annotations

from dataclasses import dataclass

import numpy as np

from . import __version__
from .db.hdf5 import Database, MeshRecord
from .errors import InputError
from .geometry.clusters import cluster_mesh
from .io.meshes import MeshData
from .io.robotfile import RobotSpec
from .params import ClusterParams, MeshParams, as_attrs


@dataclass(frozen=True)
class BuildParams:
    """Everything a build depends on besides its input files; recorded in the database."""

    cluster: ClusterParams = ClusterParams()
    mesh: MeshParams = MeshParams()
    seed: int = 0
    workers: int = 0  # 0: one per core


def _source_attrs(mesh: MeshData, kind: str, params: BuildParams) -> dict:
    attrs = {
        "kind": kind,
        "dualarm_version": __version__,
        "mesh_path": str(mesh.path),
        "mesh_sha256": mesh.sha256,
        "mesh_scale": mesh.scale,
        "mesh_watertight": mesh.watertight,
        "mesh_com_source": mesh.com_source,
        "build.seed": params.seed,
        "build.workers": params.workers,
    }
    attrs.update(as_attrs(params.cluster, "cluster"))
    attrs.update(as_attrs(params.mesh, "mesh"))
    return attrs


def build_environment_database(mesh: MeshData, params: BuildParams = BuildParams()) -> Database:
    """An environment database: the mesh and its planar clusters tagged for the environment side."""
    clusters = cluster_mesh(mesh.vertices, mesh.faces, "environment", params.cluster)
    return Database(kind="environment", attrs=_source_attrs(mesh, "environment", params),
                    mesh=MeshRecord(mesh.vertices, mesh.faces, mass=0.0, com=mesh.com), clusters=clusters)


def build_object_database(mesh: MeshData, robot: RobotSpec, mass: float | None = None,
                          params: BuildParams = BuildParams()) -> Database:
    """An object database for ``robot``: the mesh, mass and centre of mass, planar clusters.

    ``mass`` (kg) defaults to the mesh's volume times ``params.mesh.default_density``.
    """
    mass_given = mass is not None
    if mass is None:
        mass = mesh.volume * params.mesh.default_density
    elif not np.isfinite(mass) or mass <= 0:
        raise InputError(f"--mass {mass}: must be a positive number of kilograms")
    clusters = cluster_mesh(mesh.vertices, mesh.faces, "object", params.cluster)
    attrs = _source_attrs(mesh, "object", params)
    attrs.update({"robot_name": robot.name, "robot_path": str(robot.path), "robot_sha256": robot.sha256,
                  "mass_given": mass_given})
    return Database(kind="object", attrs=attrs, mesh=MeshRecord(mesh.vertices, mesh.faces, mass=float(mass),
                                                                com=mesh.com), clusters=clusters)

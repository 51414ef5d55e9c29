"""Offline builds: object and environment databases in memory, from validated inputs.

The CLI loads the inputs (io), calls one of these, and writes the result (db).
"""

from __future__ import annotations

import os
from dataclasses import dataclass, fields, replace
from pathlib import Path
from typing import Callable

import numpy as np

from . import __version__
from .db.hdf5 import Database
from .errors import InputError
from .geometry.clusters import cluster_mesh
from .grasping.candidates import plan_grasps
from .grasping.hand import HandCollider
from .io.robotfile import SIDES, RobotSpec
from .io.tomlfile import read_toml_file
from .part import Part
from .params import (ClusterParams, ContactParams, GraspParams, IKParams, MeshParams, RegraspParams, as_attrs,
                     check_handover_size, check_ranges)
from .planning.regrasp_set import build_regrasp_set

Progress = Callable[[str, int, int], None]   # (stage, done, total)


@dataclass(frozen=True)
class BuildParams:
    """Everything a build depends on besides its input files; recorded in the database."""

    cluster: ClusterParams = ClusterParams()
    contact: ContactParams = ContactParams()   # its friction: the Contacting tag of an environment's supports
    mesh: MeshParams = MeshParams()
    grasp: GraspParams = GraspParams()
    regrasp: RegraspParams = RegraspParams()
    seed: int = 0
    workers: int = 0  # 0: one per core

    @property
    def ik(self) -> IKParams:
        """The IK of the regrasp set: the default tolerances, ``regrasp.ik_restarts`` restarts."""
        return IKParams(restarts=self.regrasp.ik_restarts)


# parameters of an earlier --params file that have another home now (schema 4: one friction per contact)
RENAMED = {("cluster", "support_cone_angle"): "now [contact] friction, the Coulomb coefficient whose cone "
                                             "(atan friction) makes an upward face a support",
           ("grasp", "friction"): "now [grasp] pad_friction"}


def load_build_params(path: Path | None, seed: int = 0, workers: int = 0) -> BuildParams:
    """BuildParams from a TOML file of tables ``[cluster]``, ``[contact]``, ``[mesh]``, ``[grasp]``, ``[regrasp]``
    (any subset of each dataclass's fields; the rest keep their defaults), or the defaults.
    """
    params = BuildParams(seed=seed, workers=workers)
    if path is None:
        return params
    where = f"--params {path}"
    data, _ = read_toml_file(path, "--params")
    groups = {f.name: getattr(params, f.name) for f in fields(BuildParams) if f.name not in ("seed", "workers")}
    changes = {}
    for name, table in data.items():
        if name not in groups or not isinstance(table, dict):
            raise InputError(f"{where}: unknown table [{name}]; tables are {', '.join(f'[{g}]' for g in groups)}")
        known = {f.name: f for f in fields(groups[name]) if name != "contact" or f.name == "friction"}   # a build uses only that one
        values = {}
        for key, value in table.items():
            if key not in known:
                moved = f" ({RENAMED[name, key]})" if (name, key) in RENAMED else ""
                raise InputError(f"{where}: [{name}] has no parameter {key!r}{moved}; known: {', '.join(known)}")
            default = getattr(groups[name], key)
            try:
                values[key] = (tuple(_same_kind(d, v) for d, v in zip(default, value, strict=True))
                               if isinstance(default, tuple) else _same_kind(default, value))
            except (TypeError, ValueError):
                raise InputError(f"{where}: [{name}] {key} = {value!r}: expected a value like {default!r}") from None
        changes[name] = replace(groups[name], **values)
        check_ranges(changes[name], f"{where}: [{name}]")
    params = replace(params, **changes)
    check_handover_size(params.regrasp, params.grasp, where)
    return params


def _same_kind(default, value):
    """``value`` as the type of ``default``; TypeError unless it is of that kind (an int for an int, a
    number for a float, true/false for a flag), so 7.9 never silently becomes 7 nor "no" True."""
    if isinstance(default, bool):
        ok = isinstance(value, bool)
    elif isinstance(default, int):
        ok = isinstance(value, int) and not isinstance(value, bool)
    elif isinstance(default, float):
        ok = isinstance(value, (int, float)) and not isinstance(value, bool)
    else:
        ok = isinstance(value, type(default))
    if not ok:
        raise TypeError(f"{value!r} is not like {default!r}")
    return type(default)(value)


def _source_attrs(mesh: Part, kind: str, params: BuildParams) -> dict:
    source = mesh.source
    attrs = {
        "kind": kind,
        "dualarm_version": __version__,
        "mesh_path": str(source.path),
        "mesh_sha256": source.sha256,
        "mesh_scale": source.scale,
        "mesh_watertight": source.watertight,
        "mesh_com_source": source.com_source,
        "build.seed": params.seed,
    }
    attrs.update(as_attrs(params.cluster, "cluster"))
    attrs["contact.friction"] = params.contact.friction     # the one contact parameter a build uses
    attrs.update(as_attrs(params.mesh, "mesh"))
    return attrs


def build_environment_database(mesh: Part, params: BuildParams = BuildParams()) -> Database:
    """An environment database: the mesh (of mass 0) and its planar clusters tagged for the environment side.

    ``mesh`` is a part loaded from a file (:func:`dualarm_cli.io.meshes.load_mesh`: its ``source`` is recorded).
    """
    clusters = cluster_mesh(mesh.vertices, mesh.faces, "environment", params.cluster, params.contact.friction)
    return Database(kind="environment", attrs=_source_attrs(mesh, "environment", params),
                    mesh=mesh.but(mass=0.0, source=None), clusters=clusters)


def object_attrs(mesh: Part, robot: RobotSpec, mass_given: bool, params: BuildParams) -> dict:
    """The root attributes an object database of ``mesh`` for ``robot`` records: its sources and every parameter."""
    attrs = _source_attrs(mesh, "object", params)
    attrs.update({"robot_name": robot.name, "robot_path": str(robot.path), "robot_sha256": robot.sha256,
                  "mass_given": mass_given})
    attrs.update(as_attrs(params.grasp, "grasp"))
    attrs.update(as_attrs(params.regrasp, "regrasp"))
    attrs.update(as_attrs(params.ik, "ik"))
    return attrs


def build_object_database(mesh: Part, robot: RobotSpec, mass: float | None = None,
                          params: BuildParams = BuildParams(), progress: Progress | None = None) -> Database:
    """An object database for ``robot``: mesh, mass, centre of mass, planar clusters, grasps, DP.

    ``mesh`` is a part loaded from a file (:func:`dualarm_cli.io.meshes.load_mesh`: its ``source`` is recorded);
    ``mass`` (kg) defaults to its volume times ``params.mesh.default_density``.
    The grasp databases DG_r, DG_l (grasping/) and the regrasp set DP
    (planning/regrasp_set.py) use ``params.workers`` processes for the IK; the result
    does not depend on their number. ``progress(stage, done, total)`` is told how far it got.
    """
    mass_given = mass is not None
    if mass is None:
        mass = mesh.source.volume * params.mesh.default_density
    elif not np.isfinite(mass) or mass <= 0:
        raise InputError(f"--mass {mass}: must be a positive number of kilograms")
    clusters = cluster_mesh(mesh.vertices, mesh.faces, "object", params.cluster, hull_vertices=mesh.hull.vertices)
    attrs = object_attrs(mesh, robot, mass_given, params)
    from .robot.hand import load_hand
    from .robot.model import load_robot

    robot_model = load_robot(robot)                                  # the URDF read once, for the hands and DP
    hands = {side: load_hand(robot_model, side) for side in SIDES}
    grasps, collider = {}, None
    for k, side in enumerate(SIDES):
        if progress:
            progress("grasps", k, len(SIDES))
        collider = (HandCollider(hands[side], mesh) if collider is None
                    else collider.for_hand(hands[side]))             # one BVH of the object for both hands
        grasps[side] = plan_grasps(mesh, clusters, hands[side], params.grasp, seed=params.seed, collider=collider)
    regrasp = build_regrasp_set(robot_model, hands, grasps, mesh, params.regrasp,
                                params.grasp, params.ik, workers=params.workers or os.cpu_count() or 1,
                                seed=params.seed, progress=progress)
    return Database(kind="object", attrs=attrs, mesh=mesh.but(mass=float(mass), source=None), clusters=clusters,
                    grasps=grasps, regrasp=regrasp)


def grasp_notes(db: Database, robot: RobotSpec) -> list[str]:
    """Warnings for the user about an object database: a hand without grasps, a DP without handovers."""
    notes = []
    for side in SIDES:
        if db.grasps[side].count == 0:
            g = robot.arms[side].gripper
            notes.append(f"no grasp for the {side} hand: no pair of opposite faces or antipodal points of the object "
                         f"is {g.min_width * 1000:.1f}..{g.max_width * 1000:.1f} mm apart with the hand free of it")
    if all(db.grasps[side].count for side in SIDES) and not any(db.regrasp.reach[s].count for s in SIDES):
        notes.append("no grasp is reachable at any handover pose; adjust the regrasp.handover_* parameters")
    return notes

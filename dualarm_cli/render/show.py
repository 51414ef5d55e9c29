"""The three forms of ``dualarm show``: read the inputs, assemble the picture, write PNG and GLB."""

from __future__ import annotations

from pathlib import Path
from typing import Sequence

import numpy as np

from ..db.hdf5 import read_database
from ..io.meshes import load_mesh
from ..params import MeshParams, RenderParams
from .draw import render_png
from .glb import write_glb
from ..errors import InputError
from ..planning.plan import read_plan_file
from .placements import read_placements
from .records import Picture
from .robot_meshes import RobotMeshes
from .scene import cluster_picture, placement_picture, plan_picture


def database_picture(path: Path, grasp_sides: Sequence[str] = (), max_grasps: int = 12,
                     params: RenderParams = RenderParams()) -> Picture:
    """The clusters of an object or environment database, with the grasps of ``grasp_sides``."""
    db = read_database(path, kind=None, what="DB")
    if grasp_sides and db.grasps is None:
        raise InputError(f"DB {db.path}: an {db.kind} database holds no grasps; drop --grasps")
    return cluster_picture(db, grasp_sides, max_grasps, params)


def placements_picture(placements: Path, object_db: Path, env_db: Path, T_world_env: np.ndarray, top: int,
                       params: RenderParams = RenderParams()) -> Picture:
    """The best ``top`` placements of a ``plan-place`` output on the environment at ``T_world_env``."""
    return placement_picture(read_database(object_db, "object"), read_database(env_db, "environment"),
                             T_world_env, read_placements(placements, top), params)


def plan_file_picture(path: Path, geometry: str = "collision") -> Picture:
    """Every step of a plan JSON, the robot rebuilt from the plan's own ``robot`` entry."""
    plan = read_plan_file(path)
    robot = RobotMeshes(plan.robot.urdf, plan.robot.package_dirs, geometry, f"plan {path}: robot")
    robot_parts = [robot.parts(robot.configuration(step.q, f"plan {path}: step {i + 1}"))
                   for i, step in enumerate(plan.steps)]
    obj = load_mesh(plan.object.mesh, plan.object.scale, "plan object mesh")
    fixtures = [load_mesh(f.mesh, f.scale, f"plan fixture {f.name!r} mesh",
                          max_extent=MeshParams().max_environment_extent) for f in plan.fixtures]
    return plan_picture(plan, Path(path).name, robot_parts, (obj.vertices, obj.faces),
                        [(f.vertices, f.faces) for f in fixtures])


def write_picture(picture: Picture, png: Path | None, glb: Path | None, width: int, height: int,
                  params: RenderParams = RenderParams()) -> dict:
    """Write the PNG and/or GLB; returns what was written, for the command's JSON summary."""
    written = {}
    if png is not None:
        written["out"] = str(render_png(picture, png, width, height, params))
    if glb is not None:
        written["glb"] = str(write_glb(picture, glb))
    written["panels"] = len(picture.panels)
    return written

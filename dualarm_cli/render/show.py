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
from ..io.jsonfile import read_json_file
from ..planning.motion_json import motion_from_json
from ..planning.plan import fixtures_from_json, plan_from_json, robot_from_json
from .motion import PosedMotion
from .placements import read_placements
from .records import Picture
from .robot_meshes import RobotMeshes
from .scene import cluster_picture, fixture_parts, placement_picture, plan_picture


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


class PlanFile:
    """A plan JSON, or a ``dualarm plan-motion`` output (robot, scene and motion, no object or
    steps), read once with its robot (rebuilt from the file's own ``robot`` entry; ``geometry``
    "collision" or "visual") and its meshes, ready to be drawn in any of its forms."""

    def __init__(self, path: Path, geometry: str = "collision"):
        obj = read_json_file(path, "plan file", "give the output of `dualarm plan-pickplace` or `dualarm plan-motion`")
        what = "plan" if str(path) == "-" else f"plan file {Path(path).resolve()}"
        self.name = Path(path).name
        motion_only = isinstance(obj, dict) and obj.get("status") == "ok" and "steps" not in obj and "motion" in obj
        self.plan = None if motion_only else plan_from_json(obj, what)
        robot_ref = robot_from_json(obj, what) if motion_only else self.plan.robot
        fixtures = fixtures_from_json(obj, what) if motion_only else self.plan.fixtures
        self.robot_name, self.what = robot_ref.name, what
        self.robot = RobotMeshes(robot_ref.urdf, robot_ref.package_dirs, geometry, f"{what}: robot")
        meshes = [load_mesh(f.mesh, f.scale, f"plan fixture {f.name!r} mesh",
                            max_extent=MeshParams().max_environment_extent) for f in fixtures]
        self.fixture_meshes = [(m.vertices, m.faces) for m in meshes]
        self.fixtures = fixture_parts(fixtures, self.fixture_meshes)
        self.object_mesh = None
        if self.plan is not None:
            obj_mesh = load_mesh(self.plan.object.mesh, self.plan.object.scale, "plan object mesh")
            self.object_mesh = (obj_mesh.vertices, obj_mesh.faces)
        self.motion = None
        if "motion" in obj:
            motion = motion_from_json(obj["motion"], f"{what}: motion", needs_rest_pose=not motion_only)
            self.motion = PosedMotion(self.robot, robot_ref.name, motion, robot_ref.tool_frames, self.object_mesh,
                                      self.fixtures, f"{what}: motion")

    def still(self) -> Picture:
        """A plan's steps, one panel each; a motion-only file's segment ends (and its start)."""
        if self.plan is None:
            segments = self.motion.motion.segments
            return self.motion.frames_picture(f"{self.name}: a motion of {len(segments)} segments",
                                              [segments[0].t[0]] + [s.t[-1] for s in segments])
        robot_parts = [self.robot.parts(self.robot.configuration(step.q, f"{self.what}: step {i + 1}"))
                       for i, step in enumerate(self.plan.steps)]
        return plan_picture(self.plan, self.name, robot_parts, self.object_mesh, self.fixture_meshes)

    def filmstrip(self, frames: int) -> Picture:
        """``frames`` panels of the motion, evenly spaced in time."""
        motion = self._motion("--filmstrip")
        return motion.filmstrip(f"{self.name}: {frames} frames of a {motion.motion.end - motion.motion.start:.2f} s "
                                "motion", frames)

    def animated(self) -> Picture:
        """The motion as an animation when the file has one, else :meth:`still`."""
        if self.motion is None:
            return self.still()
        return self.motion.animated(f"{self.name}: motion")

    def _motion(self, flag: str) -> PosedMotion:
        if self.motion is None:
            raise InputError(f"{flag}: {self.what} has no 'motion' field (the plan's motion, CONTRACT.md); "
                             "plan it with `dualarm plan-pickplace` without --postures-only, "
                             "or `dualarm plan-motion` for a motion between two configurations")
        return self.motion


def write_picture(picture: Picture, png: Path | None, glb: Path | None, width: int, height: int,
                  params: RenderParams = RenderParams(), glb_picture: Picture | None = None) -> dict:
    """Write the PNG and/or GLB (of ``glb_picture`` when given, else of ``picture``); returns
    what was written, for the command's JSON summary."""
    written = {}
    if png is not None:
        written["out"] = str(render_png(picture, png, width, height, params))
    if glb is not None:
        glb_picture = glb_picture or picture
        written["glb"] = str(write_glb(glb_picture, glb))
        if glb_picture.animation is not None:
            times = glb_picture.animation.times
            written["animation"] = {"keyframes": len(times), "seconds": round(float(times[-1] - times[0]), 6),
                                    "nodes": len(glb_picture.animation.tracks)}
    written["panels"] = len(picture.panels)
    return written

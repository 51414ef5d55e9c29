"""The three forms of ``dualarm show``: read the inputs, assemble the picture, write PNG and GLB.

:func:`show` is the command's one call: a :class:`ShowRequest` (the form and its inputs) in,
the files written out.
"""

from __future__ import annotations

from dataclasses import dataclass
from pathlib import Path
from typing import Sequence

import numpy as np

from ..contract.placement import Placement, placements_from_lines
from ..contract.plan import is_motion_answer, motion_answer_from_json, plan_from_json
from ..db.hdf5 import read_database
from ..errors import InputError, NoSolution
from ..io.jsonfile import read_json_file
from ..io.meshes import check_readable_file, load_mesh
from ..params import MeshParams, RenderParams
from .draw import render_png
from .glb import write_glb
from .motion import PosedMotion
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


def read_placements(path: Path, top: int) -> tuple[Placement, ...]:
    """The first ``top`` placements of a ``dualarm plan-place`` output file (JSON Lines)."""
    path = check_readable_file(Path(path), "--placements")
    where, hint = f"--placements {path}", "give the output of `dualarm plan-place`"
    try:
        lines = path.read_text(encoding="utf-8").splitlines()
    except UnicodeDecodeError:
        raise InputError(f"{where}: not UTF-8 text; {hint}") from None
    records = []
    try:
        for placement, _ in placements_from_lines(lines, where, hint):
            records.append(placement)
            if len(records) == top:
                break
    except NoSolution as exc:
        raise InputError(f"{where}: holds no placement ({exc.reason}); nothing to show") from None
    if not records:
        raise InputError(f"{where}: is empty; {hint}")
    return tuple(records)


class PlanFile:
    """A plan JSON, or a ``dualarm plan-motion`` output (robot, scene and motion, no object or
    steps), read once with its robot (rebuilt from the file's own ``robot`` entry; ``geometry``
    "collision" or "visual") and its meshes, ready to be drawn in any of its forms."""

    def __init__(self, path: Path, geometry: str = "collision"):
        obj = read_json_file(path, "plan file", "give the output of `dualarm plan-pickplace` or `dualarm plan-motion`")
        what = "plan" if str(path) == "-" else f"plan file {Path(path).resolve()}"
        self.name = Path(path).name
        motion_only = is_motion_answer(obj)
        answer = motion_answer_from_json(obj, what) if motion_only else plan_from_json(obj, what)
        self.plan = None if motion_only else answer
        robot_ref, fixtures = answer.robot, answer.fixtures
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
        if answer.motion is not None:
            self.motion = PosedMotion(self.robot, robot_ref.name, answer.motion, robot_ref.tool_frames,
                                      self.object_mesh, self.fixtures, f"{what}: motion")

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
            raise InputError(f"{flag}: {self.what} has no 'motion' field (the plan's motion, docs/contract.md); "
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


@dataclass(frozen=True)
class ShowRequest:
    """What ``dualarm show`` draws: the ``form`` (``database``, ``placements`` or ``plan``) and its inputs.

    ``source``: the database or plan file; database form: the ``grasp_sides`` to outline and
    ``max_grasps`` of each; placements form: the ``placements`` file on ``env_db`` at
    ``T_world_env`` (4, 4) of ``object_db``, the best ``top``; plan form: the robot's
    ``geometry`` and ``filmstrip`` frames (None: the postures).
    """

    form: str
    source: Path | None = None
    grasp_sides: tuple[str, ...] = ()
    max_grasps: int = 12
    placements: Path | None = None
    object_db: Path | None = None
    env_db: Path | None = None
    T_world_env: np.ndarray | None = None
    top: int = 4
    geometry: str = "collision"
    filmstrip: int | None = None


def show(request: ShowRequest, png: Path | None, glb: Path | None, width: int, height: int,
         params: RenderParams = RenderParams()) -> dict:
    """Draw ``request`` into the PNG and/or GLB (``width`` x ``height`` px); what was written (:func:`write_picture`).

    A plan's GLB is its animated motion when it has one; its PNG the postures or the filmstrip.
    """
    glb_picture = None   # the GLB's picture where it is not the PNG's (a plan's animated motion)
    if request.form == "database":
        picture = database_picture(request.source, request.grasp_sides, request.max_grasps, params)
    elif request.form == "placements":
        picture = placements_picture(request.placements, request.object_db, request.env_db, request.T_world_env,
                                     request.top, params)
    else:
        plan = PlanFile(request.source, request.geometry)
        picture = (plan.filmstrip(request.filmstrip) if request.filmstrip is not None
                   else plan.still() if png is not None else None)
        glb_picture = plan.animated() if glb is not None else None
        picture = picture or glb_picture
    return write_picture(picture, png, glb, width, height, params, glb_picture)

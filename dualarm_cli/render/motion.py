"""A plan's motion posed in time: filmstrip frames and the keyframe tracks of an animated GLB.

The robot is posed by pinocchio forward kinematics of the motion's rows (between rows:
the straight line in joint space, as docs/contract.md says). The object rests at its
segment's ``object_pose`` while nothing holds it and follows the holding tool while held,
``T_world_object = T_world_tool @ inv(T_object_tool)`` (with two holding arms: the right
arm's, which the contract's 1 mm agreement makes as good as the left's).
"""

from __future__ import annotations

from typing import Mapping, Sequence

import numpy as np

from ..errors import InputError
from ..io.robotfile import SIDES
from ..motion.records import Motion, Segment
from ..poses import invert
from .records import Animation, Panel, Picture, PlacedMesh
from .robot_meshes import RobotMeshes
from .scene import OBJECT_RGB, PLAN_VIEW, robot_legend


class PosedMotion:
    """``motion`` on ``robot``; ``tool_frames`` (arm -> URDF frame) place a held object,
    ``object_mesh`` (vertices, faces) or None (a ``plan-motion`` output has no object);
    ``fixtures`` are drawn still in every frame. ``robot_name`` heads the legend, ``what``
    names the motion in errors."""

    def __init__(self, robot: RobotMeshes, robot_name: str, motion: Motion, tool_frames: Mapping[str, str],
                 object_mesh: tuple[np.ndarray, np.ndarray] | None, fixtures: Sequence[PlacedMesh], what: str):
        self.robot, self.motion, self.tool_frames, self.fixtures = robot, motion, dict(tool_frames), tuple(fixtures)
        self.robot_name, self.object_mesh, self.what = robot_name, object_mesh, what
        for i, segment in enumerate(motion.segments):
            if object_mesh is not None and not segment.holding and segment.T_world_object is None:
                raise InputError(f"{what}.segments[{i}]: lacks 'object_pose'; "
                                 "a segment where no arm holds the object says where it rests")
        robot.configurations(motion.joint_names, motion.segments[0].q[:1], what)   # names checked once, here

    def keyframes(self) -> tuple[np.ndarray, np.ndarray, np.ndarray]:
        """Times (K,) rising strictly, segment index (K,) and rows (K, J) of the whole motion; a
        segment's first row is dropped where it repeats the previous segment's last at the same time."""
        times, owners, rows = [], [], []
        for i, segment in enumerate(self.motion.segments):
            first = 1 if times and segment.t[0] <= times[-1][-1] else 0
            times.append(segment.t[first:])
            owners.append(np.full(len(segment.t) - first, i))
            rows.append(segment.q[first:])
        return np.concatenate(times), np.concatenate(owners), np.concatenate(rows)

    def object_pose(self, segment: Segment, q: np.ndarray) -> np.ndarray | None:
        """The object's world pose (4, 4) in ``segment`` at configuration ``q`` (nq,); None without an object."""
        if self.object_mesh is None:
            return None
        if not segment.holding:
            return segment.T_world_object
        side = next(s for s in SIDES if s in segment.holding)
        if side not in self.tool_frames:
            raise InputError(f"{self.what}: the {side} arm holds the object but robot.tool_frames names no {side} tool")
        T_world_tool = self.robot.frame_pose(q, self.tool_frames[side], f"{self.what}: robot.tool_frames.{side}")
        return T_world_tool @ invert(segment.holding[side].T_object_tool)

    def parts_at(self, time: float) -> tuple[tuple[PlacedMesh, ...], Segment]:
        """Every part (robot, fixtures, object) at ``time`` and the segment running then."""
        index, row = self.motion.at(time)
        segment = self.motion.segments[index]
        q = self.robot.configurations(self.motion.joint_names, row[None, :], self.what)[0]
        parts = self.robot.parts(q) + self.fixtures
        T_world_object = self.object_pose(segment, q)
        if T_world_object is not None:
            parts += (PlacedMesh("object", "object", *self.object_mesh, T_world_object, OBJECT_RGB, "object"),)
        return parts, segment

    def frames_picture(self, title: str, times: Sequence[float]) -> Picture:
        """One panel per time, titled with the time and the segment's kind; the same view and framing in all."""
        posed = [self.parts_at(float(t)) for t in times]
        focus = np.vstack([p.world_box_corners() for parts, _ in posed for p in parts])
        panels = tuple(Panel(f"{t:.2f} s: {segment.kind}" + _holding_words(segment), parts, PLAN_VIEW, focus)
                       for t, (parts, segment) in zip(times, posed))
        return Picture(title, panels, self._legend(posed[0][0]))

    def filmstrip(self, title: str, frames: int) -> Picture:
        """``frames`` panels evenly spaced in time from the motion's first row to its last."""
        return self.frames_picture(title, np.linspace(self.motion.start, self.motion.end, frames))

    def animated(self, title: str) -> Picture:
        """One panel at the motion's first row with an :class:`Animation` of every robot mesh and the
        object, keyframes at the motion's rows."""
        times, owners, rows = self.keyframes()
        rising = np.concatenate([[True], np.diff(times.astype(np.float32)) > 0])   # glTF times are float32
        times, owners, rows = times[rising], owners[rising], rows[rising]
        q = self.robot.configurations(self.motion.joint_names, rows, self.what)
        placements = np.array([self.robot.placements(qk) for qk in q])            # (K, M, 4, 4)
        tracks = {f"robot/{name}": placements[:, m] for m, (_, name, *_) in enumerate(self.robot.meshes)}
        if self.object_mesh is not None:
            tracks["object"] = np.array([self.object_pose(self.motion.segments[i], qk) for i, qk in zip(owners, q)])
        parts, _ = self.parts_at(float(times[0]))
        focus = np.vstack([p.world_box_corners() for p in parts])
        panel = Panel(f"motion, {times[-1] - times[0]:.2f} s", parts, PLAN_VIEW, focus)
        return Picture(title, (panel,), self._legend(parts), Animation(times, tracks))

    def _legend(self, parts: Sequence[PlacedMesh]):
        return robot_legend(self.robot_name, [p for p in parts if p.role == "robot"], self.object_mesh is not None)


def _holding_words(segment: Segment) -> str:
    holding = [side for side in SIDES if side in segment.holding]
    return f" ({' + '.join(holding)} holding)" if holding else ""

"""The plan form of ``dualarm view``: the cell and the part posed at one time of the motion, a timeline with the
steps marked, play/pause and speed, the segment shown (kind, moving arms, holding hands), the grasp frames, and the
clearance of the configuration shown, with buttons to the closest approach of each class (docs/view.md).
"""

from __future__ import annotations

import threading
from pathlib import Path

import numpy as np
import viser

from ..check.classes import CLASSES
from ..io.jsonfile import read_json_file
from ..io.robotfile import SIDES, load_robot_spec
from ..render.robot_meshes import RobotMeshes
from ..render.scene import OBJECT_RGB
from ..render.show import PlanFile
from ..errors import InputError
from .clearance import LiveClearance, checked_approaches
from .stage import GEOMETRIES, RobotNodes, add_fixtures, place, rgb255
from .timeline import approach_label, clearance_words, holders, segment_words, step_marks

NEAREST = "nearest of all"
SPEEDS = ("0.25", "0.5", "1", "2", "4")
_LINE_RGB = (1.0, 0.0, 0.6)


class PlanView:
    """A plan file (``path``, with a ``motion``) on ``server``; ``scene``: the user's scene TOML for the clearance
    (the check's fixtures), or None for the plan's own; ``geometry``: the robot geometry drawn first; ``check``: run
    `dualarm check` in the background for the closest-approach buttons."""

    def __init__(self, server: viser.ViserServer, path: Path, scene=None, geometry: str = "collision",
                 check: bool = True):
        self.server, self.lock = server, threading.RLock()
        self.file = PlanFile(path, geometry)
        if self.file.plan is None or self.file.motion is None:
            raise InputError(f"{self.file.what}: dualarm view shows a plan with a motion (the output of "
                             "`dualarm plan-pickplace` without --postures-only)")
        self.document = read_json_file(path, "plan file", "give the output of `dualarm plan-pickplace`")
        self.scene_file, self.plan = scene, self.file.plan
        self.posed, self.motion = self.file.motion, self.file.motion.motion
        ref = self.plan.robot
        other = next(g for g in GEOMETRIES if g != geometry)
        robots = {geometry: self.file.robot,
                  other: RobotMeshes(ref.urdf, ref.package_dirs, other, f"{self.file.what}: robot")}
        self.robot = RobotNodes(server, robots, geometry)
        spec = load_robot_spec(str(ref.description))
        self.first_joints = {side: spec.arms[side].joints[0] for side in SIDES}
        add_fixtures(server, self.file.fixtures)
        vertices, faces = self.file.object_mesh
        self.object = server.scene.add_mesh_simple("/object", np.asarray(vertices, np.float32),
                                                   np.asarray(faces, np.uint32), color=rgb255(OBJECT_RGB))
        self._grasp_frames()
        self.tools = {s: server.scene.add_frame(f"/tools/{s}", axes_length=0.06, axes_radius=0.003) for s in SIDES}
        self.hold_labels = {s: server.scene.add_label(f"/tools/{s}/holds", f"{s} holds", visible=False)
                            for s in SIDES}
        self.line = server.scene.add_line_segments("/clearance/line", np.zeros((1, 2, 3), np.float32),
                                                   rgb255(_LINE_RGB), thickness=4, thickness_units="screen")
        self.line_label = server.scene.add_label("/clearance/label", "", depth_test=False)
        self.clearance = LiveClearance(self.document, scene)
        self.marks = step_marks(self.plan, self.motion)
        self.pinned: tuple[float, int] | None = None     # (time, segment) a closest-approach button chose
        self.playing = False
        self._gui()
        self.show(self.motion.start)
        if check:
            threading.Thread(target=self._checked, daemon=True).start()

    def _grasp_frames(self) -> None:
        """Every grasp of the plan's steps as a frame on the object (``/object/grasps/<step>_<side>``)."""
        seen, self.grasp_handles = set(), []
        for step in self.plan.steps:
            for side, grip in step.holding.items():
                key = (side, np.round(grip.T_object_tool, 6).tobytes())
                if key in seen:
                    continue
                seen.add(key)
                frame = self.server.scene.add_frame(f"/object/grasps/{step.name}_{side}", axes_length=0.04,
                                                    axes_radius=0.002)
                place(frame, grip.T_object_tool)
                self.grasp_handles.append(frame)

    def _gui(self) -> None:
        gui = self.server.gui
        self.segment_md = gui.add_markdown("loading")
        marks = tuple((round(m.t, 3), f"{m.index + 1} {m.name}") for m in self.marks)
        self.time = gui.add_slider("time (s)", min=float(self.motion.start), max=float(self.motion.end), step=0.01,
                                   initial_value=float(self.motion.start), marks=marks,
                                   hint="the motion's time; the marks are the plan's steps")
        self.time.on_update(lambda _: self.show(self.time.value))
        self.play = gui.add_button("Play", icon=viser.Icon.PLAYER_PLAY)
        self.play.on_click(lambda _: self._toggle())
        self.speed = gui.add_dropdown("speed", SPEEDS, initial_value="1")
        steps = gui.add_button_group("go to step", [f"{m.index + 1} {m.name}" for m in self.marks])
        steps.on_click(lambda event: self._goto(self.marks[[f"{m.index + 1} {m.name}" for m in self.marks]
                                                           .index(event.target.value)].t))
        self.geometry = gui.add_dropdown("robot geometry", GEOMETRIES, initial_value=self.robot.shown)
        self.geometry.on_update(lambda _: self._with_lock(self.robot.show, self.geometry.value))
        self.frames = gui.add_checkbox("grasp frames", True)
        self.frames.on_update(lambda _: self._frames_visible(self.frames.value))
        with gui.add_folder("Clearance now"):
            self.pair = gui.add_dropdown("pair drawn", (NEAREST,) + CLASSES, initial_value=NEAREST)
            self.pair.on_update(lambda _: self.show(self.time.value))
            self.clearance_md = gui.add_markdown("")
        with gui.add_folder("Closest approach (dualarm check)") as self.approach_folder:
            self.approach_md = gui.add_markdown("running `dualarm check` on the plan...")

    def _with_lock(self, fn, *args) -> None:
        with self.lock:
            fn(*args)

    def _frames_visible(self, visible: bool) -> None:
        for frame in list(self.tools.values()) + self.grasp_handles:
            frame.visible = visible

    def _toggle(self) -> None:
        self.playing = not self.playing
        self.play.label = "Pause" if self.playing else "Play"
        self.play.icon = viser.Icon.PLAYER_PAUSE if self.playing else viser.Icon.PLAYER_PLAY
        if self.playing and self.time.value >= self.motion.end:
            self.time.value = float(self.motion.start)

    def _goto(self, time: float, segment: int | None = None) -> None:
        """Move the timeline to ``time`` (s); ``segment`` names the segment at a boundary (the check's)."""
        self.playing = False
        self.pinned = None if segment is None else (round(float(time), 2), segment)
        self.time.value = round(float(time), 2)
        self.show(self.time.value)

    def tick(self, dt: float) -> None:
        """Advance the timeline by ``dt`` s of wall time times the speed while playing; stop at the end."""
        if not self.playing:
            return
        t = min(self.time.value + dt * float(self.speed.value), float(self.motion.end))
        self.time.value = round(t, 2)
        if t >= self.motion.end:
            self._toggle()

    def show(self, time: float) -> None:
        """Pose the robot, the part, the tools and the nearest pair at ``time`` (s); update the panels."""
        with self.lock:
            index, row = self.motion.at(float(time))
            if self.pinned is not None and self.pinned[0] == round(float(time), 2):
                index = self.pinned[1]
            segment = self.motion.segments[index]
            q = self.robot.model.configurations(self.motion.joint_names, row[None, :], self.posed.what)[0]
            with self.server.atomic():
                self.robot.pose(q)
                self.robot.tint(self.first_joints, segment.arms)
                place(self.object, self.posed.object_pose(segment, q))
                for side in SIDES:
                    T_world_tool = self.robot.model.frame_pose(q, self.plan.robot.tool_frames[side], "tool frame")
                    place(self.tools[side], T_world_tool)
                    self.hold_labels[side].visible = side in holders(segment)
                approaches = self.clearance.at(index, row)
                self._draw_pair(approaches)
            self.segment_md.content = segment_words(self.motion, index, float(time))

    def _draw_pair(self, approaches) -> None:
        chosen = self.pair.value
        drawn = next((a for a in approaches if chosen in (NEAREST, a.cls)), None)
        self.clearance_md.content = clearance_words(approaches, drawn.cls if drawn else None)
        self.line.visible = self.line_label.visible = drawn is not None
        if drawn is None:
            return
        self.line.points = np.array([drawn.points], np.float32)
        self.line_label.position = 0.5 * (drawn.points[0] + drawn.points[1])
        self.line_label.text = f"{drawn.cls} {drawn.distance * 1000:.1f} mm"

    def _checked(self) -> None:
        """The check's closest approach of each class, as buttons (run once, off the GUI's threads)."""
        try:
            figures = checked_approaches(self.document, self.scene_file)
        except InputError as exc:
            self.approach_md.content = f"dualarm check could not run: {exc}"
            return
        found = {c: f for c, f in figures.items() if f and f.get("clearance") is not None}
        self.approach_md.content = ("Where `dualarm check` found each class nearest (proved bounds between rows); "
                                    "click to go there." if found else "no class came within reach")
        with self.approach_folder:
            for cls, figure in sorted(found.items(), key=lambda item: item[1]["clearance"]):
                button = self.server.gui.add_button(f"{cls}: {approach_label(figure)}",
                                                    hint=f"{figure['shapes'][0]} ↔ {figure['shapes'][1]}")
                button.on_click(lambda _, c=cls, f=figure: self._approach(c, f))

    def _approach(self, cls: str, figure: dict) -> None:
        self.pair.value = cls
        self._goto(figure["t"], int(figure["segment"]))

"""A hand-built plan with a motion in the contract's format, for `dualarm check`'s motion tests.

A 3 x 3 x 6 cm box is picked by the right hand from the table at (0.65, -0.45) and placed at
(0.75, -0.30) (by default). The motion: transit from home to 6 cm above the grasp, approach,
close, lift (10 cm), transfer, lower, open, retreat 6 cm. Each segment is a straight line in joint space between two IK
solutions (seeded from each other), timed by a cubic (smoothstep) profile at half the URDF's
velocity limits and half the acceleration limits of the description written beside it (rows
every 0.05 s), so that a valid motion is valid by construction and each test breaks one thing.
"""

from __future__ import annotations

import copy
import math
from pathlib import Path

import numpy as np
import trimesh

from dualarm_cli.io.robotfile import load_robot_spec
from dualarm_cli.io.scene import load_scene
from dualarm_cli.contract.plan import ObjectRef, Plan, RobotRef, Step
from dualarm_cli.motion.records import Grip
from dualarm_cli.poses import pose_to_json
from dualarm_cli.robot.ik import solve_ik
from dualarm_cli.robot.model import load_robot
from conftest import DEMO_SCENE, GAP, ROOT, TABLE_TOP

HALF = np.array([0.015, 0.015, 0.03])      # the test box: 3 x 3 x 6 cm, standing
WIDTH = 0.03
ACCELERATION = 4.0       # rad/s^2, every joint, in the test's robot description
PERIOD = 0.05


def resting(x, y, lift=0.0):
    T = np.eye(4)
    T[:3, 3] = [x, y, TABLE_TOP + HALF[2] + GAP + lift]
    return T


def top_grasp(angle=0.0):
    """Tool z pointing down through the box's centre, pads closing along a horizontal axis turned by ``angle``."""
    c, s = np.cos(angle), np.sin(angle)
    T = np.eye(4)
    T[:3, :3] = np.array([[c, -s, 0], [s, c, 0], [0, 0, 1]]) @ np.diag([1.0, -1.0, -1.0])
    return T


def box_cell(folder: Path):
    """Baxter at the demo table and the test box written to ``folder``: (spec, robot, scene, box path)."""
    box = folder / "box.stl"
    trimesh.creation.box(2 * HALF).export(box)
    spec = load_robot_spec("baxter")
    return spec, load_robot(spec), load_scene(DEMO_SCENE), box


def up(T, dz):
    T = T.copy()
    T[2, 3] += dz
    return T


def description_with_accelerations(folder: Path) -> Path:
    """Baxter's description with an [acceleration_limits] table (every joint ACCELERATION rad/s^2)."""
    spec = load_robot_spec("baxter")
    robot = load_robot(spec)
    text = (ROOT / "robots" / "baxter.toml").read_text().split("\n[acceleration_limits]")[0]   # the shipped table replaced
    text += "\n[acceleration_limits]\n" + "".join(f"{n} = {ACCELERATION}\n" for n in robot.joint_names())
    path = folder / "baxter_acc.toml"
    path.write_text(text)
    return path


class MotionPlan:
    """The plan (JSON) and the pieces it was made of."""

    def __init__(self, folder: Path, description: Path | None = None, place_xy=(0.75, -0.30), lift_by=0.10):
        self.box = folder / "box.stl"
        trimesh.creation.box(2 * HALF).export(self.box)
        self.spec = load_robot_spec(str(description) if description else "baxter")
        self.robot = load_robot(self.spec)
        self.scene = load_scene(DEMO_SCENE)
        self.names = self.robot.joint_names()
        G = top_grasp()
        T_pick, T_place = resting(0.65, -0.45), resting(*place_xy)
        grasp_pick = self._ik(T_pick @ G, None)
        pre_pick = self._ik(up(T_pick @ G, 0.06), grasp_pick)
        lift = self._ik(up(T_pick @ G, lift_by), grasp_pick)
        place = self._ik(T_place @ G, grasp_pick)
        above_place = self._ik(up(T_place @ G, lift_by), place)
        post_place = self._ik(up(T_place @ G, 0.06), place)
        opened = self.spec.arms["right"].gripper.max_width
        home = self.robot.q_home.copy()
        q = lambda arm, width: self.robot.configuration({"right": arm}, {"right": width}, n=1)[0]  # noqa: E731
        held = {"right": {"T_object_tool": pose_to_json(G), "width": WIDTH}}
        pick_q, place_q = q(grasp_pick, WIDTH), q(place, WIDTH)
        self.segments = [
            ("transit", {}, T_pick, home, q(pre_pick, opened)),
            ("approach", {}, T_pick, q(pre_pick, opened), q(grasp_pick, opened)),
            ("grasp", {}, T_pick, q(grasp_pick, opened), pick_q),
            ("lift", held, None, pick_q, q(lift, WIDTH)),
            ("transfer", held, None, q(lift, WIDTH), q(above_place, WIDTH)),
            ("place", held, None, q(above_place, WIDTH), place_q),
            ("release", {}, T_place, place_q, q(place, opened)),
            ("retreat", {}, T_place, q(place, opened), q(post_place, opened)),
        ]
        steps = [Step("pick", T_pick, {"right": Grip(G, WIDTH)}, dict(zip(self.names, pick_q))),
                 Step("place", T_place, {"right": Grip(G, WIDTH)}, dict(zip(self.names, place_q)))]
        plan = Plan("right", RobotRef.from_spec(self.spec), ObjectRef(self.box, 1.0, 0.1, np.zeros(3)),
                    self.scene.fixtures, T_pick, T_place, tuple(steps), {"total": 0.0})
        self.json = plan.to_json()
        self.json["motion"] = self.motion()
        self.pick_q = pick_q

    def _ik(self, T_world_tool, seed_q):
        r = solve_ik(self.robot.arms["right"].chain, T_world_tool[None], q_first=None if seed_q is None else seed_q[None])
        assert r.ok[0]
        return r.q[0]

    def motion(self, segments=None) -> dict:
        """The contract's motion of ``segments`` (kind, holding, object pose or None, q from, q to), timed."""
        vmax = self.robot.model.velocityLimit
        out, t0 = [], 0.0
        for kind, holding, T_object, qa, qb in segments or self.segments:
            dq = np.abs(qb - qa)
            # smoothstep s = 3u^2 - 2u^3: peak speed 1.5 |dq| / T, peak acceleration 6 |dq| / T^2
            T = max(3.0 * float(np.max(dq / vmax)), math.sqrt(12.0 * float(np.max(dq)) / ACCELERATION), 2 * PERIOD)
            n = math.ceil(T / PERIOD)
            u = np.arange(n + 1) / n
            s = 3 * u ** 2 - 2 * u ** 3
            rows = qa + np.outer(s, qb - qa)
            seg = {"kind": kind, "holding": copy.deepcopy(holding), "t": list(t0 + u * n * PERIOD),
                   "q": rows.tolist()}
            if T_object is not None:
                seg["object_pose"] = pose_to_json(T_object)
            out.append(seg)
            t0 += n * PERIOD
        return {"joint_names": list(self.names), "segments": out}

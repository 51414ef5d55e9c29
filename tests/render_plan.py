"""A plan in the docs/contract.md format built by hand (no planner): Baxter near home, the bar in its hands.

Used by tests/test_render.py and bench/render.py until real plans exist.
"""

from __future__ import annotations

import json
from pathlib import Path

import numpy as np
import pinocchio as pin

from dualarm_cli.io.robotfile import load_robot_spec
from dualarm_cli.io.scene import load_scene
from dualarm_cli.poses import invert, pose_to_json
from conftest import DEMO_SCENE, OBJECTS

OBJECT = OBJECTS / "bar.stl"
# the tool's z axis (approach) points down the object's -z, the jaws close across the bar's 4 cm (y)
T_OBJECT_TOOL = np.array([[1.0, 0.0, 0.0, 0.0], [0.0, -1.0, 0.0, 0.0], [0.0, 0.0, -1.0, 0.0], [0.0, 0.0, 0.0, 1.0]])
WIDTH = 0.04
# (step name, holding arms, arm carrying the object, change of right_s0 and left_s0 from home, rad)
STEPS = (("pick", ("right",), "right", (0.0, 0.0)),
         ("handover", ("right", "left"), "right", (0.35, -0.35)),
         ("place", ("left",), "left", (0.0, 0.2)))


def hand_built_plan(path: Path, robot: str = "baxter", scene: Path = DEMO_SCENE) -> Path:
    """Write a three-step plan JSON (pick, handover, place) to ``path`` and return it."""
    spec = load_robot_spec(robot)
    fixtures = load_scene(scene).fixtures
    model = pin.buildModelFromUrdf(str(spec.urdf))
    data = model.createData()
    steps = []
    for name, holding, carrier, (d_right, d_left) in STEPS:
        q_named = {model.names[j]: 0.0 for j in range(1, model.njoints)}
        q_named.update(spec.home)
        q_named["right_s0"] += d_right
        q_named["left_s0"] += d_left
        for side in holding:
            gripper = spec.arms[side].gripper
            q_named.update(zip(gripper.finger_joints, map(float, gripper.finger_values(WIDTH))))
        q = pin.neutral(model)
        for joint, value in q_named.items():
            q[model.idx_qs[model.getJointId(joint)]] = value
        pin.framesForwardKinematics(model, data, q)
        T_world_tool = data.oMf[model.getFrameId(spec.arms[carrier].tool_frame)].homogeneous
        T_world_object = T_world_tool @ invert(T_OBJECT_TOOL)
        steps.append({"name": name, "object_pose": pose_to_json(T_world_object),
                      "holding": {side: {"T_object_tool": pose_to_json(T_OBJECT_TOOL), "width": WIDTH} for side in holding},
                      "q": q_named})
    plan = {"status": "ok", "strategy": "handover",
            "robot": {"name": spec.name, "description": str(spec.path), "urdf": str(spec.urdf), "srdf": str(spec.srdf),
                      "package_dirs": [str(p) for p in spec.package_dirs],
                      "tool_frames": {side: arm.tool_frame for side, arm in spec.arms.items()}},
            "object": {"mesh": str(OBJECT), "scale": 1.0, "mass": 0.2, "com": [0.0, 0.0, 0.0]},
            "scene": {"fixtures": [{"name": f.name, "mesh": str(f.mesh), "scale": f.scale,
                                    "pose": pose_to_json(f.T_world_fixture)} for f in fixtures]},
            "start": steps[0]["object_pose"], "goal": steps[-1]["object_pose"], "steps": steps,
            "timing_s": {"total": 0.0}}
    path.write_text(json.dumps(plan))
    return path

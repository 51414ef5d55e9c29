"""Plans for the physics replay's tests, edited with the robot's own kinematics (pinocchio), not the simulator's."""

from __future__ import annotations

import json

import numpy as np
import pinocchio as pin

from dualarm_cli.io.robotfile import load_robot_spec
from dualarm_cli.robot.model import load_robot


def taker_finger_into_held_part(plan: dict, depth: float = 0.015) -> tuple[dict, float]:
    """The plan with the taker's way into a handover edited: its tool slides sideways along its closing axis,
    ramped in over its transit, kept through its approach and closing, ramped out over the giver's release, so
    far that one open finger comes in along the approach axis ``depth`` (m) inside the part the other hand
    holds: the finger tip rams the held part. Each row's arm values move by the Jacobian's least-squares step
    (pinocchio). Returns the plan and the slide (m)."""
    plan = json.loads(json.dumps(plan))
    robot = load_robot(load_robot_spec(plan["robot"]["description"]))
    names = plan["motion"]["joint_names"]
    order = [names.index(n) for n in robot.joint_names()]
    segments = plan["motion"]["segments"]
    k_hand = next(i for i, s in enumerate(segments) if s["kind"] == "handover")
    taker = segments[k_hand]["arms"][0]
    transit, approach, handover, release = segments[k_hand - 2:k_hand + 2]
    gripper = robot.spec.arms[taker].gripper
    grip_width = release["holding"][taker]["width"]
    q_open = np.array(approach["q"][-1])[order]
    open_width = float(np.mean((q_open[robot.finger_index[taker]] - gripper.finger_offset) / gripper.finger_per_width))
    slide = 0.5 * (open_width - grip_width) + depth
    model, data = robot.model, robot.model.createData()
    fid = model.getFrameId(robot.spec.arms[taker].tool_frame)
    idx = robot.arms[taker].q_index
    columns = [names.index(n) for n in robot.spec.arms[taker].joints]
    ramps = ((transit, lambda f: f), (approach, lambda f: 1.0), (handover, lambda f: 1.0), (release, lambda f: 1.0 - f))
    for seg, ramp in ramps:
        t0, t1 = seg["t"][0], seg["t"][-1]
        for k, t in enumerate(seg["t"]):
            q = np.array(seg["q"][k])[order]
            pin.framesForwardKinematics(model, data, q)
            move = slide * (data.oMf[fid].rotation @ gripper.closing_axis)
            J = pin.computeFrameJacobian(model, data, q, fid, pin.LOCAL_WORLD_ALIGNED)[:3, idx]
            step = np.linalg.lstsq(J, ramp((t - t0) / (t1 - t0)) * move, rcond=None)[0]
            for c, value in zip(columns, q[idx] + step):
                seg["q"][k][c] = float(value)
    return plan, slide

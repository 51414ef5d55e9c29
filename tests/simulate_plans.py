"""Plans for the physics replay's tests, edited with the robot's own kinematics (pinocchio), not the simulator's."""

from __future__ import annotations

import json

import numpy as np
import pinocchio as pin
import trimesh

from dualarm_cli.io.robotfile import load_robot_spec
from dualarm_cli.poses import invert, pose_from_json
from dualarm_cli.robot.model import load_robot


def left_end_of_part(robot, plan: dict, segment: dict, row: int) -> np.ndarray:
    """A world point inside the part held by the right hand at ``row`` of a segment, near the left arm: a third of
    the way from its mesh vertex of largest y to its centre of mass."""
    names = plan["motion"]["joint_names"]
    q = np.array(segment["q"][row])[[names.index(n) for n in robot.joint_names()]]
    T_object_tool = pose_from_json(segment["holding"]["right"]["T_object_tool"])
    T_world_object = robot.tool_pose("right", q[None])[0] @ invert(T_object_tool)
    mesh = trimesh.load(plan["object"]["mesh"], force="mesh")
    vertices = mesh.vertices * plan["object"]["scale"] @ T_world_object[:3, :3].T + T_world_object[:3, 3]
    com = T_world_object[:3, :3] @ np.asarray(plan["object"]["com"]) + T_world_object[:3, 3]
    end = vertices[np.argmax(vertices[:, 1])]
    return end + (com - end) / 3.0


def reach_with_left_hand(robot, q_full: np.ndarray, T_world_target: np.ndarray) -> np.ndarray:
    """Left arm joint values (7,) that put the left tool frame at ``T_world_target`` (damped least squares on the
    pose error, from the arm's values in ``q_full``)."""
    model = robot.model
    data = model.createData()
    fid = model.getFrameId(robot.spec.arms["left"].tool_frame)
    idx = robot.arms["left"].q_index
    q = q_full.copy()
    for _ in range(500):
        pin.framesForwardKinematics(model, data, q)
        current = data.oMf[fid]
        error = np.concatenate([T_world_target[:3, 3] - current.translation,
                                pin.log3(T_world_target[:3, :3] @ current.rotation.T)])
        if np.linalg.norm(error) < 1e-5:
            break
        J = pin.computeFrameJacobian(model, data, q, fid, pin.LOCAL_WORLD_ALIGNED)[:, idx]
        q[idx] += J.T @ np.linalg.solve(J @ J.T + 1e-4 * np.eye(6), error)
        q[idx] = np.clip(q[idx], model.lowerPositionLimit[idx], model.upperPositionLimit[idx])
    return q[idx]


def pushing_pose(robot, plan: dict, segment: dict, row: int, depth: float = 0.01) -> np.ndarray:
    """A left tool pose coming down from above, one finger pad (at half the closed jaw width from the tool
    frame) on the part's left end, ``depth`` (m) into it."""
    point = left_end_of_part(robot, plan, segment, row)
    gripper = robot.spec.arms["left"].gripper
    T = np.eye(4)
    T[:3, :3] = np.column_stack([[1.0, 0.0, 0.0], [0.0, -1.0, 0.0], [0.0, 0.0, -1.0]])   # approach axis down
    T[:3, 3] = point + [0.0, 0.5 * gripper.min_width, -depth]
    return T


def knock_in_transfer(plan: dict) -> tuple[dict, float]:
    """The plan with its transfer edited: the free left arm swings so that its closed fingers push 2 cm into the
    part the right hand holds, from the left, at the middle of the transfer (a sin^2 bump in time over
    the lift, transfer and set-down, out and back). Returns the plan and how far (m) the left tool is from its pushing pose at that row (pinocchio's
    forward kinematics)."""
    plan = json.loads(json.dumps(plan))
    robot = load_robot(load_robot_spec(plan["robot"]["description"]))
    names = plan["motion"]["joint_names"]
    order = [names.index(n) for n in robot.joint_names()]
    held = [s for s in plan["motion"]["segments"] if "right" in s["holding"]]
    segment = next(s for s in held if s["kind"] == "transfer")
    mid = len(segment["t"]) // 2
    q_mid = np.array(segment["q"][mid])[order]
    mirror = {"s0": -1, "s1": 1, "e0": -1, "e1": 1, "w0": -1, "w1": 1, "w2": -1}   # Baxter's arms mirror in y
    for name in robot.spec.arms["left"].joints:
        suffix = name.split("_")[-1]
        q_mid[robot.joint_names().index(name)] = mirror[suffix] * q_mid[robot.joint_names().index(f"right_{suffix}")]
    target = pushing_pose(robot, plan, segment, mid)
    q_left = reach_with_left_hand(robot, q_mid, target)
    columns = [names.index(n) for n in robot.spec.arms["left"].joints]
    t0, t1, t_mid = held[0]["t"][0], held[-1]["t"][-1], segment["t"][mid]
    for seg in held:
        for k, t in enumerate(seg["t"]):
            phase = (t - t0) / (t_mid - t0) if t <= t_mid else 1.0 + (t - t_mid) / (t1 - t_mid)
            bump = np.sin(0.5 * np.pi * phase) ** 2
            row = seg["q"][k]
            start = np.array([row[c] for c in columns])
            for c, value in zip(columns, start + bump * (q_left - start)):
                row[c] = float(value)
    q_check = np.array(segment["q"][mid])[order]
    miss = float(np.linalg.norm(robot.tool_pose("left", q_check[None])[0][:3, 3] - target[:3, 3]))
    return plan, miss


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

"""An independent reading of a plan's ``motion`` (docs/contract.md, "The plan's motion") for the motion tests.

It trusts nothing the motion layer computed: object poses come from pinocchio's FK of the
holding arms' tool frames at every sample, samples lie every 0.005 rad of joint travel on
the straight lines between rows, and the collision pairs are those the contract names.
"""

from __future__ import annotations

import numpy as np
import pinocchio as pin

from dualarm_cli.io.meshes import load_mesh
from dualarm_cli.io.robotfile import SIDES, load_robot_spec
from dualarm_cli.io.scene import Fixture, Scene
from dualarm_cli.poses import pose_from_json
from dualarm_cli.robot.collision import CollisionChecker, scene_obstacles
from dualarm_cli.robot.model import load_robot
from pathlib import Path

STEP = 0.005          # rad between samples (the contract asks for 0.01 or finer)
REST_BAND = 0.01      # m: object vs its support is not judged this close to a rest


def fk_tool(robot, side, q):
    """T_world_tool (4, 4) of the ``side`` tool frame by pinocchio's own frame FK."""
    model, data = robot.model, robot.data
    pin.framesForwardKinematics(model, data, q)
    return data.oMf[model.getFrameId(robot.spec.arms[side].tool_frame)].homogeneous.copy()


def dense(q: np.ndarray, step: float = STEP) -> np.ndarray:
    """The rows ``q`` (K, n) with the straight lines between them sampled every ``step`` (rad, m for fingers)."""
    out = [q[:1]]
    for a, b in zip(q[:-1], q[1:]):
        n = max(1, int(np.ceil(np.abs(b - a).max() / step)))
        out.append(a + (np.arange(1, n + 1)[:, None] / n) * (b - a))
    return np.concatenate(out)


def sweep(answer: dict, rests=()) -> dict:
    """Check ``answer``'s motion; returns counts. Asserts every claim (AssertionError names the segment)."""
    spec, robot, checker, has_part = cell(answer)
    motion = answer["motion"]
    assert motion["joint_names"] == robot.joint_names()
    rests = [np.asarray(T) for T in rests]
    samples = 0
    previous_end, previous_T = None, None
    for k, seg in enumerate(motion["segments"]):
        where = f"segment {k} ({seg['kind']})"
        t, q = np.array(seg["t"]), np.array(seg["q"])
        check_timing(robot, spec, t, q, previous_end, where)
        previous_end = (t[-1], q[-1])
        Q = dense(q)
        samples += len(Q)
        if not has_part:
            assert checker.collides(Q).sum() == 0, where + ": collides"
            continue
        previous_T = check_object(robot, checker, seg, q, Q, rests, previous_T, where)
    return {"samples": samples, "segments": len(motion["segments"])}


def cell(answer: dict):
    """``(spec, robot, checker, has_part)`` of the answer's robot, fixtures and part, loaded from its own fields."""
    spec = load_robot_spec(answer["robot"]["description"])
    robot = load_robot(spec)
    fixtures = tuple(Fixture(f["name"], Path(f["mesh"]), f["scale"], pose_from_json(f["pose"]), None)
                     for f in answer["scene"]["fixtures"])
    obstacles = scene_obstacles(Scene(path=Path("."), robot=str(spec.path), fixtures=fixtures))
    part = None
    if "object" in answer:
        mesh = load_mesh(answer["object"]["mesh"], answer["object"]["scale"], "object")
        part = (mesh.vertices, mesh.faces)
    return spec, robot, CollisionChecker(robot, obstacles, part), part is not None


def check_timing(robot, spec, t: np.ndarray, q: np.ndarray, previous_end, where: str) -> None:
    """One segment's times (K,) s and rows (K, nq): rising, joined to the previous segment's end ``(t, q)``, within
    the joint limits, the velocity limits and the acceleration limits (finite differences on the rows)."""
    assert len(t) >= 2 and np.all(np.diff(t) > 0), where
    if previous_end is not None:
        assert t[0] == previous_end[0] and np.array_equal(q[0], previous_end[1]), where + ": not joined"
    lo, hi = robot.model.lowerPositionLimit, robot.model.upperPositionLimit
    assert np.all(q >= lo - 1e-9) and np.all(q <= hi + 1e-9), where + ": joint limits"
    v_max = robot.model.velocityLimit
    a_max = np.array([spec.acceleration_limits.get(n, np.inf) for n in robot.joint_names()])
    v = np.diff(q, axis=0) / np.diff(t)[:, None]
    assert np.all(np.abs(v) <= v_max * (1 + 1e-6)), where + f": velocity {np.max(np.abs(v) / v_max):.3f} x limit"
    if len(t) > 2:
        a = np.diff(v, axis=0) / (0.5 * (np.diff(t)[:-1] + np.diff(t)[1:]))[:, None]
        assert np.all(np.abs(a) <= a_max * (1 + 1e-6)), where + ": acceleration"


def check_object(robot, checker, seg: dict, q: np.ndarray, Q: np.ndarray, rests, previous_T, where: str) -> np.ndarray:
    """One segment with the part, at its dense samples ``Q`` (S, nq) of rows ``q`` (K, nq): the hands agree on the
    object (FK), it does not jump from ``previous_T`` (4, 4), the robot is free, no link is in the object, and a
    carried object hits no fixture away from the ``rests``. Returns the object's last pose (4, 4)."""
    moving = [s for s in SIDES if np.abs(q[:, robot.arms[s].q_index] - q[0, robot.arms[s].q_index]).max() > 0
              or np.abs(q[:, robot.finger_index[s]] - q[0, robot.finger_index[s]]).max() > 0]
    holding = {s: pose_from_json(h["T_object_tool"]) for s, h in seg["holding"].items()}
    if holding:
        side = next(s for s in SIDES if s in holding)
        T = np.array([fk_tool(robot, side, x) @ np.linalg.inv(holding[side]) for x in Q])
        for other in holding:
            T2 = np.array([fk_tool(robot, other, x) @ np.linalg.inv(holding[other]) for x in Q])
            assert np.abs(T2[:, :3, 3] - T[:, :3, 3]).max() <= 1e-3, where + ": the hands disagree on the object"
    else:
        T = np.broadcast_to(pose_from_json(seg["object_pose"]), (len(Q), 4, 4))
    if previous_T is not None:   # the object does not jump between segments (it stays in the hand)
        assert np.abs(T[0] - previous_T).max() <= 1e-3, where + ": the object jumps"
    free_fingers = tuple(s for s in SIDES if s in holding or s in moving)
    moves = bool(holding) and np.abs(T[:, :3, 3] - T[0, :3, 3]).max() > 1e-9
    near = np.zeros(len(Q), bool)
    for R in rests:
        near |= np.linalg.norm(T[:, :3, 3] - R[:3, 3], axis=1) < REST_BAND
    robot_only = checker.pair_mask(holding=None)
    hit = checker.collides_masked(Q, robot_only, T)
    assert not hit.any(), where + f": the robot collides at sample {np.flatnonzero(hit)[0]}"
    obj = checker.pair_mask(robot=False, fixtures=False, holding=free_fingers, object_fixtures=False)
    hit = checker.collides_masked(Q, obj, T)
    assert not hit.any(), where + ": a robot link is in the object"
    if moves:
        far = ~near
        fx = np.zeros(len(checker.geometry_model.collisionPairs), bool)
        fx[checker.object_fixture_pairs] = True
        hit = checker.collides_masked(Q[far], fx, T[far])
        assert not hit.any(), where + ": the carried object hits a fixture"
    return T[-1]

"""The reference of an exported trajectory: what a ROS 2 controller given ``dualarm export``'s output would follow.

The export is read back (:func:`~dualarm_cli.export.reader.read_export`) and its joints are renamed back to the
plan's with the ``--joint-map`` it was written with. Each trajectory is followed as a
``joint_trajectory_controller`` follows it (:func:`~dualarm_cli.interpolation.controller_spline`: quintic with
accelerations, cubic with velocities only, linear with positions only), holding its first point before and its last
point after. The fingers follow the export's gripper commands, not the plan's rows: from a command's time the
fingers move in a straight line to the commanded values as fast as their limits let them, from rest to rest (the
URDF's velocity limit, 5 m/s on Baxter, and the robot description's acceleration limit: 1 m/s^2, a full stroke in
about 0.3 s, as the plan's own finger moves), and a hand that was commanded
to grasp squeezes (``[simulate] squeeze``) in step with that travel (one that was commanded to release stops
squeezing in step with it). A joint of neither arm that the export leaves out (``--per-arm`` leaves out Baxter's
``head_pan``, and refuses a plan that moves it) rests at the plan's first row.

An export that is not the plan's (a joint missing or unknown, another duration, another start or end) is an
:class:`~dualarm_cli.errors.InputError` naming the difference. See docs/simulate.md, "Replaying an export".
"""

from __future__ import annotations

from dataclasses import dataclass
from pathlib import Path

import numpy as np

from ..errors import InputError
from ..export.layout import read_joint_map
from ..export.reader import ExportedTrajectory, JointCommand, read_export
from ..interpolation import PointEvaluator, controller_spline, interpolation_name
from ..io.robotfile import SIDES
from ..robot.model import Robot

SAME_CONFIGURATION = 1e-6      # rad (m): the export's first and last points are the plan's first and last rows


@dataclass(frozen=True)
class GripMove:
    """A gripper command executed: from ``t`` (plan clock, s) the ``side`` fingers go from ``start`` to ``end``
    (finger values) in ``duration`` s, from rest to rest, accelerating for ``ramp`` s at the start and braking as
    long at the end (a trapezoid, or a triangle where ``2 ramp == duration``), and the hand's squeeze from
    ``squeeze_from`` to ``squeeze_to`` (1 for a command that closes the jaw, 0 for one that opens it)."""

    t: float
    side: str
    start: np.ndarray
    end: np.ndarray
    duration: float
    squeeze_from: float
    squeeze_to: float
    ramp: float = 0.0

    def progress(self, time: float) -> tuple[float, float]:
        """The share (0..1) of the travel done at ``time`` (plan clock) and its rate (1/s)."""
        tau, T, r = time - self.t, self.duration, self.ramp
        if T <= 0 or tau >= T:
            return 1.0, 0.0
        if tau <= 0:
            return 0.0, 0.0
        peak = 1.0 / (T - r)                      # the cruise rate: the share covered is peak (T - r)
        if tau < r:
            return 0.5 * peak / r * tau ** 2, peak * tau / r
        if tau > T - r:
            return 1.0 - 0.5 * peak / r * (T - tau) ** 2, peak * (T - tau) / r
        return peak * (tau - 0.5 * r), peak


def finger_travel(distance: float, v_max: float, a_max: float) -> tuple[float, float]:
    """(duration, ramp) s of the quickest rest-to-rest move over ``distance`` (m) within the speed ``v_max`` (m/s)
    and the acceleration ``a_max`` (m/s^2; inf: none, the speed reached at once)."""
    if distance <= 0:
        return 0.0, 0.0
    if not np.isfinite(a_max):
        return distance / v_max, 0.0
    if distance <= v_max ** 2 / a_max:           # a triangle: it never reaches v_max
        ramp = float(np.sqrt(distance / a_max))
        return 2 * ramp, ramp
    return distance / v_max + v_max / a_max, v_max / a_max


class ExportReference:
    """The reference of an export on the plan's clock (the export's time 0 is the plan's first row): ``at(t)`` the
    robot's ``q``, ``qd``, ``qdd`` (robot joint order), ``grip_levels(t)`` the squeeze of each hand, ``t`` the
    motion's start and end, ``segment_at(t)`` the plan segment running then (what the judges compare with)."""

    def __init__(self, robot: Robot, groups: list, rest: np.ndarray, moves: list[GripMove], start: float,
                 segment_starts: np.ndarray):
        self.groups = groups                  # (robot columns, PointEvaluator of its spline, end time)
        self.rest = rest                      # (nq,): the robot at the plan's first row
        self.moves = moves
        self.start = start
        self.segment_starts = segment_starts
        self.fingers = {side: robot.finger_index[side] for side in SIDES}
        self.t = np.array([start, start + max(g[2] for g in groups)])
        self.linear_segments = 0

    def at(self, time: float) -> tuple[np.ndarray, np.ndarray, np.ndarray]:
        tau = time - self.start
        q, qd, qdd = self.rest.copy(), np.zeros_like(self.rest), np.zeros_like(self.rest)
        for columns, evaluate, end in self.groups:
            values = evaluate(min(max(tau, 0.0), end))
            q[columns] = values[0]
            if 0.0 < tau < end:
                qd[columns], qdd[columns] = values[1], values[2]
        for side in SIDES:
            move, _ = self._move(side, time)
            if move is not None:
                share, rate = move.progress(time)
                q[self.fingers[side]] = move.start + share * (move.end - move.start)
                qd[self.fingers[side]] = rate * (move.end - move.start)
        return q, qd, qdd

    def grip_levels(self, time: float) -> dict[str, float]:
        """Each hand's squeeze (0..1), in step with its last command's travel."""
        levels = {}
        for side in SIDES:
            move, progress = self._move(side, time)
            levels[side] = 0.0 if move is None else move.squeeze_from + progress * (move.squeeze_to - move.squeeze_from)
        return levels

    def _move(self, side: str, time: float) -> tuple[GripMove | None, float]:
        move = None
        for m in self.moves:
            if m.side == side and m.t <= time:
                move = m
        if move is None:
            return None, 0.0
        return move, move.progress(time)[0]

    def segment_at(self, time: float) -> int:
        return int(np.clip(np.searchsorted(self.segment_starts, time, side="right") - 1, 0,
                           len(self.segment_starts) - 1))


def export_reference(path: Path, joint_map: Path | None, replay) -> tuple[ExportReference, dict]:
    """The :class:`ExportReference` of the export at ``path`` for the plan of ``replay`` (a
    :class:`~dualarm_cli.simulate.plan_input.Replay`), and what the report says of it."""
    exported = read_export(path)
    robot, plan_names = replay.robot, tuple(replay.plan.motion.joint_names)
    renamed = read_joint_map(joint_map, plan_names)
    back = dict(zip(renamed, plan_names))
    names = robot.joint_names()
    fingers = {n for side in SIDES for n in robot.spec.arms[side].gripper.finger_joints}
    rows = replay.rows
    first, last = rows[0][1][0], rows[-1][1][-1]
    where = f"--trajectory {path}"
    groups, covered, kinds = [], set(), set()
    for points in exported.trajectories:
        unknown = [n for n in points.names if n not in back]
        if unknown:
            raise InputError(f"{where}: names joints the plan does not have: {unknown}; give --joint-map the file the "
                             "export was written with, or export this plan again")
        keep = [k for k, n in enumerate(points.names) if back[n] not in fingers]
        twice = sorted(covered & {back[points.names[k]] for k in keep})
        if twice:
            raise InputError(f"{where}: two trajectories both move {twice}; a controller takes each joint once")
        columns = np.array([names.index(back[points.names[k]]) for k in keep], int)
        covered |= {names[c] for c in columns}

        def pick(values):
            return None if values is None else values[:, keep]

        spline = controller_spline(points.t, points.q[:, keep], pick(points.qd), pick(points.qdd))
        kinds.add(interpolation_name(points.qd is not None, points.qdd is not None))
        groups.append((columns, PointEvaluator(spline), float(points.t[-1])))
    _check_covered(where, names, fingers, covered, rows, robot)
    t0 = float(rows[0][0][0])
    reference = ExportReference(robot, groups, np.asarray(first, float).copy(),
                                _moves(exported, back, robot, first, t0, where), t0,
                                np.array([float(r[0][0]) for r in rows]))
    _check_ends(where, reference, rows, names, fingers, covered, first, last)
    info = {"format": exported.fmt, "path": str(Path(path).resolve()), "interpolation": sorted(kinds),
            "trajectories": len(groups), "gripper_commands": len(reference.moves),
            "rest_joints": sorted(set(names) - covered - fingers)}
    return reference, info


def _check_covered(where, names, fingers, covered, rows, robot) -> None:
    """Every arm joint is in the export; a joint of neither arm it leaves out does not move in the plan."""
    arm_joints = [j for side in SIDES for j in robot.spec.arms[side].joints]
    missing = [j for j in arm_joints if j not in covered]
    if missing:
        raise InputError(f"{where}: not this plan's export: it leaves out the joints {missing}; export the plan "
                         "again (and give --joint-map if it renamed them)")
    q = np.vstack([r[1] for r in rows])
    moved = [n for k, n in enumerate(names) if n not in covered and n not in fingers and np.ptp(q[:, k]) > 1e-9]
    if moved:
        raise InputError(f"{where}: not this plan's export: the plan moves {moved}, which the export leaves out")


def _check_ends(where, reference, rows, names, fingers, covered, first, last) -> None:
    """The export lasts as long as the plan (to within its last interval) and starts and ends at its rows."""
    duration = float(rows[-1][0][-1] - rows[0][0][0])
    lasts = float(reference.t[-1] - reference.t[0])
    spacing = max(float(g[1].x[-1] - g[1].x[-2]) for g in reference.groups)
    if not (duration - 1e-6 <= lasts <= duration + spacing + 1e-6):
        raise InputError(f"{where}: not this plan's export: it lasts {lasts:.6g} s, the plan {duration:.6g} s; export "
                         "this plan again")
    columns = np.array([k for k, n in enumerate(names) if n in covered])
    for label, q_export, q_plan in (("starts", reference.at(reference.t[0])[0], first),
                                    ("ends", reference.at(reference.t[-1])[0], last)):
        off = np.abs(q_export[columns] - np.asarray(q_plan)[columns])
        if off.max() > SAME_CONFIGURATION:
            k = columns[int(off.argmax())]
            raise InputError(f"{where}: not this plan's export: it {label} {off.max():.3g} rad away from the plan "
                             f"({names[k]}); export this plan again")


def _moves(exported: ExportedTrajectory, back: dict, robot: Robot, first: np.ndarray, start: float,
           where: str) -> list[GripMove]:
    """The gripper commands as moves of the fingers on the plan's clock (the export's 0 at ``start``), each from
    where the previous one left them. A command that narrows the jaw squeezes (a force-limited gripper closing
    presses on what it meets), one that widens it stops squeezing, whatever the command is called."""
    current = {side: np.asarray(first, float)[robot.finger_index[side]] for side in SIDES}
    squeeze = {side: 0.0 for side in SIDES}
    # the slowest finger's limits: URDF velocity, the description's acceleration (all fingers of a hand move as one)
    speed = {side: float(np.min(robot.velocity_limit[robot.finger_index[side]])) for side in SIDES}
    accel = {side: float(np.min(robot.acceleration_limit[robot.finger_index[side]])) for side in SIDES}
    moves = []
    for command in exported.commands:
        if isinstance(command, JointCommand):
            side, end = _command_side(command, back, robot, where)
        else:
            side, end = command.side, robot.finger_values(command.side, command.width)[0]
        g = robot.spec.arms[side].gripper
        closing = np.mean((end - current[side]) / g.finger_per_width) < 0
        begin = current[side]
        duration, ramp = finger_travel(float(np.max(np.abs(end - begin))), speed[side], accel[side])
        moves.append(GripMove(start + float(command.t), side, begin, end, duration, squeeze[side],
                              1.0 if closing else 0.0, ramp))
        current[side], squeeze[side] = end, moves[-1].squeeze_to
    return moves


def _command_side(command: JointCommand, back: dict, robot: Robot, where: str) -> tuple[str, np.ndarray]:
    """The hand a joint-state command is for, and its finger values in the description's order."""
    plan_names = [back.get(n) for n in command.names]
    for side in SIDES:
        joints = robot.spec.arms[side].gripper.finger_joints
        if sorted(n for n in plan_names if n) == sorted(joints) and None not in plan_names:
            return side, np.array([command.values[plan_names.index(j)] for j in joints])
    raise InputError(f"{where}: a gripper command at t = {command.t:.4f} s names {list(command.names)}, not the "
                     "finger joints of one hand; give --joint-map the file the export was written with")

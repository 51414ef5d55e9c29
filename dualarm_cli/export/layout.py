"""What goes where in an export: the arms' joint groups, the grippers' widths and commands, renamed joints.

Everything here is on the plan's records and the robot description; no file is written.
"""

from __future__ import annotations

import tomllib
from dataclasses import dataclass, replace
from pathlib import Path

import numpy as np

from ..errors import InputError
from ..io.robotfile import SIDES, RobotSpec


@dataclass(frozen=True)
class Group:
    """The joints of one trajectory message: ``side`` (None: every joint but the fingers), plan column indices."""

    side: str | None
    columns: tuple[int, ...]


WIDTH_CHANGE = 5e-4      # m: a hand whose jaw width changes more over a segment is sent a command for it
# m: a jaw within this of its width at a segment's start has not begun its move (a blended retreat into a transit
# home rings its fingers by under a micrometre from the retreat's first row: the spline of the joined rows), and one
# that has moved by JAW_MOVED has
JAW_STILL, JAW_MOVED = 1e-6, 1e-4
ACTIONS = ("grasp", "release", "open", "close")     # what a gripper command does (GripperEvent.action)


@dataclass(frozen=True)
class GripperEvent:
    """A gripper command: at ``t`` (s) the ``side`` hand starts to close on (``grasp``) or open off (``release``)
    the object, or to ``open`` or ``close`` without it, towards jaw width ``width`` (m), its finger joints
    (``columns``) towards ``values``."""

    t: float
    side: str
    action: str
    width: float
    columns: tuple[int, ...]
    values: tuple[float, ...]


def groups(spec: RobotSpec, joint_names: tuple[str, ...], per_arm: bool, q: np.ndarray) -> list[Group]:
    """One group per arm (its joints in the description's order) with ``per_arm``, else one of every joint but the
    fingers (plan order). With ``per_arm`` a joint of neither arm that moves in ``q`` (N, nq) is an error."""
    fingers = {j for s in SIDES for j in spec.arms[s].gripper.finger_joints}
    if not per_arm:
        return [Group(None, tuple(k for k, n in enumerate(joint_names) if n not in fingers))]
    arm_joints = {j for s in SIDES for j in spec.arms[s].joints} | fingers
    moving = [n for k, n in enumerate(joint_names) if n not in arm_joints and np.ptp(q[:, k]) > 1e-9]
    if moving:
        raise InputError(f"--per-arm: the plan moves {moving}, which belong to neither arm; export without "
                         "--per-arm (one trajectory of every joint)")
    return [Group(s, tuple(joint_names.index(j) for j in spec.arms[s].joints)) for s in SIDES]


def widths(spec: RobotSpec, joint_names: tuple[str, ...], q: np.ndarray) -> dict[str, np.ndarray]:
    """Each side's jaw width (m) at every row of ``q`` (N, nq): the mean over its fingers of the width their
    joint values stand for (finger = offset + per_width * width)."""
    out = {}
    for side in SIDES:
        g = spec.arms[side].gripper
        cols = [joint_names.index(j) for j in g.finger_joints]
        out[side] = np.mean((q[:, cols] - g.finger_offset) / g.finger_per_width, axis=1)
    return out


def gripper_events(spec: RobotSpec, motion) -> list[GripperEvent]:
    """The gripper commands of a motion, in time order, each in its segment i at the row from which its jaw moves
    there (:func:`_leaves`; the segment's start where it does not: a grasp change's fingers move from its first row; a jaw that
    closes on the way home moves only once the retreat before it, in the same segment, is done): a hand that holds in
    i + 1 and not in i closes during i (``grasp``, to the held width); a hand that held in i - 1 and not in i opens
    during i (``release``, to the width of i's last row); a hand that holds in none of them and whose jaw width
    changes by more than :data:`WIDTH_CHANGE` over i (opening before an approach, closing after a retreat) is sent
    ``open`` or ``close`` to the width of i's last row, once per move of the jaw: where the jaw goes on the same way
    in i + 1 (a transit cut into pieces by the other arm's boundaries, by however little), the command of i takes
    the width there instead."""
    names = tuple(motion.joint_names)
    events = []
    moving: dict[str, tuple] = {}     # side -> (its open or close command, the segment it reaches, +1 opening or -1)
    for i, seg in enumerate(motion.segments):
        jaws = widths(spec, names, seg.q)
        for side in SIDES:
            cols = tuple(names.index(j) for j in spec.arms[side].gripper.finger_joints)
            after = motion.segments[i + 1].holding if i + 1 < len(motion.segments) else {}
            before = motion.segments[i - 1].holding if i else {}
            first, last = float(jaws[side][0]), float(jaws[side][-1])
            found = _command(side in seg.holding, side in before, side in after, first, last)
            way = float(np.sign(last - first)) if abs(last - first) > 1e-12 else 0.0
            going = moving.pop(side, None)
            if going is not None and going[1] == i - 1 and way == going[2] and way \
                    and (found is None or found[0] == events[going[0]].action):   # the same move, on into this one
                values = tuple(float(v) for v in spec.arms[side].gripper.finger_values(last))
                events[going[0]] = replace(events[going[0]], width=last, values=values)
                moving[side] = (going[0], i, way)
                continue
            if found is None:
                continue
            action, width = found
            if action == "grasp":
                width = after[side].width
            if action in ("open", "close"):
                moving[side] = (len(events), i, way)
            values = tuple(float(v) for v in spec.arms[side].gripper.finger_values(width))
            events.append(GripperEvent(float(seg.t[_leaves(jaws[side])]), side, action, float(width), cols, values))
    return sorted(events, key=lambda e: e.t)


def _leaves(jaw: np.ndarray) -> int:
    """The row a segment's jaw widths ``jaw`` (K,) leave their first value from: the last within :data:`JAW_STILL` of
    it before they are :data:`JAW_MOVED` away (0 where they never are)."""
    off = np.abs(jaw - jaw[0])
    moved = np.flatnonzero(off > JAW_MOVED)
    if not len(moved):
        return 0
    return int(np.flatnonzero(off[:moved[0]] <= JAW_STILL)[-1])


def _command(holds: bool, held_before: bool, holds_after: bool, first: float, last: float):
    """(action, width) of a hand's command in a segment (:func:`gripper_events`; a grasp's width is the next
    segment's hold, given as None here), or None: the jaw widths at its ``first`` and ``last`` rows (m)."""
    if holds_after and not holds:
        return "grasp", None
    if held_before and not holds:
        return "release", last
    if not holds and abs(last - first) > WIDTH_CHANGE:
        return ("open" if last > first else "close"), last
    return None


def read_joint_map(path: Path | None, joint_names: tuple[str, ...]) -> tuple[str, ...]:
    """The exported joint names: ``joint_names`` renamed by the TOML table ``old = "new"`` at ``path`` (None: as
    they are). A name the plan lacks, a value that is not a string, or two joints given one name is an error."""
    if path is None:
        return joint_names
    where = f"--joint-map {path}"
    try:
        table = tomllib.loads(Path(path).read_text(encoding="utf-8"))
    except FileNotFoundError:
        raise InputError(f"{where}: no such file; give a TOML file of old = \"new\" joint names") from None
    except (OSError, UnicodeDecodeError, tomllib.TOMLDecodeError) as exc:
        raise InputError(f"{where}: not a readable TOML file ({exc}); give old = \"new\" joint names") from None
    unknown = sorted(k for k in table if k not in joint_names)
    if unknown:
        raise InputError(f"{where}: names joints the plan does not have: {unknown}; the plan's joints are "
                         f"{list(joint_names)}")
    bad = sorted(k for k, v in table.items() if not isinstance(v, str) or not v)
    if bad:
        raise InputError(f"{where}: {bad} must map to non-empty strings (the controller's joint names)")
    renamed = tuple(table.get(n, n) for n in joint_names)
    twice = sorted({n for n in renamed if renamed.count(n) > 1})
    if twice:
        raise InputError(f"{where}: two joints would both be called {twice}; give each joint its own name")
    return renamed

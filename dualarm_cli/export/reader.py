"""Reading an export back: what a controller would be given, from any of the four formats (docs/export.md, "Reading
an export back").

A rosbag2 (sqlite3 or MCAP) is read with ``rosbags``, a YAML stream with ``ruamel.yaml``, the tables with the csv
rules of :mod:`.table` and ``numpy.load``. The answer is an :class:`ExportedTrajectory`: the trajectories (one per
``JointTrajectory``, or the table's one), their times from the first trajectory's start, and the gripper commands
on that clock. Nothing here knows the plan: comparing the two is the caller's work.
"""

from __future__ import annotations

import csv
import zipfile
from dataclasses import dataclass
from pathlib import Path
from types import SimpleNamespace

import numpy as np

from ..errors import InputError
from ..io.robotfile import SIDES
from .layout import ACTIONS
from .ros import GRIPPER, TRAJECTORY
from .table import RATES, WIDTH


@dataclass(frozen=True)
class Points:
    """One trajectory: ``names`` (n,) as exported, times ``t`` (M,) s from the export's start, rising strictly,
    ``q`` (M, n), and ``qd``, ``qdd`` (M, n) when its points carry them (else None)."""

    names: tuple[str, ...]
    t: np.ndarray
    q: np.ndarray
    qd: np.ndarray | None
    qdd: np.ndarray | None


@dataclass(frozen=True)
class JointCommand:
    """A gripper command as a ROS message gives it: at ``t`` s, the joints ``names`` (as exported) to ``values``."""

    t: float
    names: tuple[str, ...]
    values: tuple[float, ...]


@dataclass(frozen=True)
class TableEvent:
    """A gripper command as a table gives it: at ``t`` s the ``side`` hand starts to ``action`` (``grasp``,
    ``release``, ``open``, ``close``) towards jaw width ``width`` (m)."""

    t: float
    side: str
    action: str
    width: float


@dataclass(frozen=True)
class ExportedTrajectory:
    fmt: str
    path: Path
    trajectories: list[Points]
    commands: list          # JointCommand (ros2-bag, ros2-yaml) or TableEvent (csv, npz), in time order


def export_format(path: Path) -> str:
    """The format of an export at ``path``: a rosbag2 folder (``metadata.yaml`` inside), ``.csv``, ``.npz``,
    ``.yaml``/``.yml``."""
    path = Path(path)
    if path.is_dir():
        if (path / "metadata.yaml").is_file():
            return "ros2-bag"
        raise InputError(f"--trajectory {path}: a folder without metadata.yaml is not a rosbag2; give a bag, .csv, "
                         ".npz or .yaml written by `dualarm export`")
    if not path.is_file():
        raise InputError(f"--trajectory {path}: no such file or folder; give the output of `dualarm export`")
    formats = {".csv": "csv", ".npz": "npz", ".yaml": "ros2-yaml", ".yml": "ros2-yaml"}
    if path.suffix.lower() not in formats:
        raise InputError(f"--trajectory {path}: unknown kind of export {path.suffix!r}; give a rosbag2 folder, "
                         ".csv, .npz or .yaml written by `dualarm export`")
    return formats[path.suffix.lower()]


def read_export(path: Path) -> ExportedTrajectory:
    """Read the export at ``path`` (:func:`export_format`); :class:`InputError` naming what is malformed."""
    path = Path(path)
    fmt = export_format(path)
    where = f"--trajectory {path}"
    try:
        if fmt == "ros2-bag":
            trajectories, commands = _from_messages(_bag_messages(path), where)
        elif fmt == "ros2-yaml":
            trajectories, commands = _from_messages(_yaml_messages(path), where)
        else:
            columns = _csv_columns(path) if fmt == "csv" else _npz_columns(path)
            trajectories, commands = _from_table(columns, where)
    except InputError:
        raise
    except (OSError, ValueError, KeyError, TypeError, AttributeError, IndexError, zipfile.BadZipFile) as exc:
        raise InputError(f"{where}: not a readable {fmt} export ({type(exc).__name__}: {exc}); write it again with "
                         "`dualarm export`") from None
    return ExportedTrajectory(fmt, path, trajectories, sorted(commands, key=lambda c: c.t))


def _bag_messages(path: Path) -> list[tuple[str, int, object]]:
    """``(type, log time ns, message)`` of every trajectory and joint-state message of a bag."""
    from rosbags.highlevel import AnyReader

    with AnyReader([path]) as reader:
        wanted = [c for c in reader.connections if c.msgtype in (TRAJECTORY, GRIPPER)]
        return [(c.msgtype, stamp, reader.deserialize(raw, c.msgtype)) for c, stamp, raw in reader.messages(wanted)]


def _namespace(value):
    if isinstance(value, dict):
        return SimpleNamespace(**{k: _namespace(v) for k, v in value.items()})
    if isinstance(value, list):
        return [_namespace(v) for v in value]
    return value


def _yaml_messages(path: Path) -> list[tuple[str, int, object]]:
    from ruamel.yaml import YAML

    documents = list(YAML(typ="safe", pure=True).load_all(path.read_text(encoding="utf-8")))
    out = []
    for doc in documents:
        if doc.get("type") in (TRAJECTORY, GRIPPER):
            message = _namespace(doc["message"])
            out.append((doc["type"], _stamp(message.header.stamp), message))
    return out


def _stamp(time) -> int:
    return int(time.sec) * 10 ** 9 + int(time.nanosec)


def _field(points: list, name: str, n: int, where: str) -> np.ndarray | None:
    """The (M, n) values of a point field, None when no point carries it; some points without it is an error."""
    rows = [np.asarray(getattr(p, name), float).ravel() for p in points]
    if all(len(r) == 0 for r in rows):
        return None
    if any(len(r) != n for r in rows):
        raise InputError(f"{where}: some points carry {n} {name} and others not; a controller needs them on every "
                         "point or none")
    return np.array(rows)


def _from_messages(messages: list, where: str) -> tuple[list[Points], list[JointCommand]]:
    trajectories = [m for kind, _, m in messages if kind == TRAJECTORY]
    if not trajectories:
        raise InputError(f"{where}: holds no {TRAJECTORY} message; give a bag or YAML written by `dualarm export`")
    start = min(_stamp(m.header.stamp) for m in trajectories)
    out = []
    for msg in trajectories:
        names = tuple(msg.joint_names)
        at = f"{where}: the trajectory of {list(names)}"
        offset = (_stamp(msg.header.stamp) - start) * 1e-9
        t = offset + np.array([_stamp(p.time_from_start) * 1e-9 for p in msg.points])
        q = _field(msg.points, "positions", len(names), at)
        if q is None:
            raise InputError(f"{at}: its points carry no positions")
        qd = _field(msg.points, "velocities", len(names), at)
        qdd = _field(msg.points, "accelerations", len(names), at)
        out.append(_points(names, t, q, qd, qdd, at))
    commands = [JointCommand((_stamp(m.header.stamp) - start) * 1e-9, tuple(m.name),
                             tuple(float(v) for v in m.position)) for kind, _, m in messages if kind == GRIPPER]
    return out, commands


def _points(names, t, q, qd, qdd, where: str) -> Points:
    if len(t) < 2 or not np.all(np.diff(t) > 0):
        raise InputError(f"{where}: needs at least two points at rising times_from_start")
    for values in (q, qd, qdd):
        if values is not None and not np.all(np.isfinite(values)):
            raise InputError(f"{where}: holds a value that is not a finite number")
    return Points(tuple(names), t, q, qd, qdd)


def _csv_columns(path: Path) -> dict[str, list[str]]:
    with open(path, newline="", encoding="utf-8") as handle:
        rows = list(csv.reader(handle))
    if not rows:
        raise InputError(f"--trajectory {path}: is empty; write it again with `dualarm export --format csv`")
    header, body = rows[0], rows[1:]
    return {name: [row[k] for row in body] for k, name in enumerate(header)}


def _npz_columns(path: Path) -> dict[str, np.ndarray]:
    """The npz's arrays in the CSV's column names (``pos.<joint>``, ``width.<side>``, ``event``...)."""
    with np.load(path, allow_pickle=False) as stored:
        names = [str(n) for n in stored["joint_names"]]
        out = {"t": stored["t"], "event": stored["event"]}
        for key, prefix in RATES:
            out.update({f"{prefix}.{n}": stored[key][:, k] for k, n in enumerate(names)})
        out.update({f"{WIDTH}.{s}": stored["widths"][:, k] for k, s in enumerate(stored["sides"])})
        out["commands"] = [TableEvent(float(t), str(s), str(a), float(w)) for t, s, a, w in
                           zip(stored["event_t"], stored["event_side"], stored["event_action"], stored["event_width"])]
    return out


def _from_table(columns: dict, where: str) -> tuple[list[Points], list[TableEvent]]:
    """The table's one trajectory (every ``pos.`` column, with its ``vel.`` and ``acc.`` ones) and its commands:
    the npz's own, or for a CSV each ``event`` cell's command with the width its side's column holds at the sample
    before that side's next command (or at the last sample): where the jaw went."""
    for key in ("t", "event"):
        if key not in columns:
            raise InputError(f"{where}: has no {key!r} column; write it again with `dualarm export`")
    (_, pos), (_, vel), (_, acc) = RATES
    names = tuple(c[len(pos) + 1:] for c in columns if c.startswith(f"{pos}."))
    t = np.asarray(columns["t"], float)

    def block(prefix):
        keys = [f"{prefix}.{n}" for n in names]
        if not all(k in columns for k in keys):
            return None
        return np.column_stack([np.asarray(columns[k], float) for k in keys]) if names else None

    trajectory = _points(names, t - t[0], block(pos), block(vel), block(acc), where)
    if "commands" in columns:
        return [trajectory], [TableEvent(c.t - t[0], c.side, c.action, c.width) for c in columns["commands"]]
    found = [(k, *cmd.split(":")) for k, cell in enumerate(columns["event"]) if cell for cmd in str(cell).split(";")]
    events = []
    for k, action, side in found:
        if side not in SIDES or action not in ACTIONS:
            raise InputError(f"{where}: event {action}:{side} at t = {t[k]:g} s; expected ACTION:SIDE, ACTION one of "
                             f"{', '.join(ACTIONS)}")
        later = [j for j, _, s in found if s == side and j > k]
        until = (later[0] - 1) if later else len(t) - 1
        events.append(TableEvent(float(t[k] - t[0]), side, action, float(columns[f"{WIDTH}.{side}"][until])))
    return [trajectory], events

"""``dualarm export``: a plan's motion in the forms controllers and other tools take (docs/export.md).

:func:`build_export` turns a decoded plan (or ``plan-motion`` answer) into an :class:`Export`: the motion's rows
joined into one trajectory with velocities and accelerations (:mod:`.trajectory`), sampled at a fixed rate, the
joints grouped per message, the grippers' widths and commands (:mod:`.layout`). :func:`write_export` writes it as
a rosbag2 or YAML of ROS 2 messages (:mod:`.ros`) or a CSV or npz table (:mod:`.table`), atomically.
"""

from __future__ import annotations

from dataclasses import dataclass
from pathlib import Path

import numpy as np

from ..contract.fields import positive
from ..contract.plan import is_motion_answer, motion_answer_from_json, plan_from_json
from ..errors import InputError
from ..io.files import atomic_output
from ..io.robotfile import load_robot_spec
from .layout import GripperEvent, Group, groups, gripper_events, read_joint_map, widths
from .trajectory import Samples, Trajectory, resample, trajectory_from_motion

FORMATS = ("ros2-bag", "ros2-yaml", "csv", "npz")
DEFAULT_RATE = 100.0       # Hz, for a plan that records no control period
MAX_RATE = 10_000.0        # Hz: a controller's update rate is at most a few kHz; more would only fill the disk


@dataclass(frozen=True)
class Export:
    """What every format writes: ``samples`` at the fixed rate, the exported joint ``names`` (renamed; plan column
    order), the message ``groups``, jaw ``widths`` (side -> (M,) m), gripper ``events``, whether the messages carry
    ``accelerations`` (the plan records them), the messages' start stamp ``start_ns`` (ns), and ``notes``."""

    samples: Samples
    names: tuple[str, ...]
    groups: list[Group]
    widths: dict[str, np.ndarray]
    events: list[GripperEvent]
    accelerations: bool
    start_ns: int
    notes: tuple[str, ...]


def build_export(document, rate: float | None = None, per_arm: bool = False, joint_map: Path | None = None,
                 start_time: float = 0.0) -> Export:
    """The :class:`Export` of a decoded plan or ``plan-motion`` answer. ``rate`` (Hz) defaults to the plan's
    control period, else 100 Hz; ``start_time`` (s) is the messages' header stamp."""
    if rate is not None and not (np.isfinite(rate) and 0 < rate <= MAX_RATE):
        raise InputError(f"--rate {rate}: expected a positive number of samples per second (Hz), at most {MAX_RATE:g}")
    if not (np.isfinite(start_time) and 0 <= start_time < 2 ** 31):
        raise InputError(f"--start-time {start_time}: expected seconds from 0 to 2^31 (a ROS time)")
    if is_motion_answer(document):
        answer = motion_answer_from_json(document)
        motion, robot = answer.motion, answer.robot
    else:
        plan = plan_from_json(document)
        if plan.motion is None:
            raise InputError("plan: has no motion (made with --postures-only?); plan it again without that flag")
        motion, robot = plan.motion, plan.robot
    top = document["motion"]
    traj = trajectory_from_motion(motion, top["segments"])
    notes = []
    if traj.derived:
        notes.append("the plan records no velocities (qd): they and the accelerations were derived from its rows "
                     "(the clamped cubic spline through each segment's rows, at rest where each segment starts and "
                     "ends; docs/export.md)")
    recorded = top.get("control_period")
    if recorded is not None:
        recorded = positive(recorded, "plan: motion.control_period")
    period = 1.0 / rate if rate is not None else recorded or 1.0 / DEFAULT_RATE
    spec = load_robot_spec(str(robot.description))
    samples = resample(traj, float(period))
    names = read_joint_map(joint_map, traj.joint_names)
    return Export(samples, names, groups(spec, traj.joint_names, per_arm, traj.q),
                  widths(spec, traj.joint_names, samples.q), gripper_events(spec, motion), traj.quintic,
                  int(round(start_time * 1e9)), tuple(notes))


def write_export(export: Export, fmt: str, out: Path, storage: str | None = None) -> Path:
    """Write ``export`` as ``fmt`` (one of :data:`FORMATS`) at ``out``; nothing is left half-written."""
    from . import ros, table

    if fmt == "ros2-bag":
        ros.write_bag(export, out, ros.storage_for(Path(out), storage))
        return Path(out).absolute()
    writer = {"ros2-yaml": ros.write_yaml, "csv": table.write_csv, "npz": table.write_npz}[fmt]
    with atomic_output(out) as tmp:
        writer(export, tmp)
    return Path(out).resolve()


__all__ = ["Export", "FORMATS", "Trajectory", "build_export", "write_export"]

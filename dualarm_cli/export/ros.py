"""ROS 2 messages of an export, and their two files: a rosbag2 (``rosbags``, sqlite3 or MCAP) and YAML.

Topics (docs/contract.md, "dualarm export"): ``/robot/limb/<side>/follow_joint_trajectory`` (``--per-arm``) or
``/robot/limbs/follow_joint_trajectory`` carry one ``trajectory_msgs/msg/JointTrajectory`` each;
``/robot/end_effector/<side>_gripper/command`` one ``sensor_msgs/msg/JointState`` per gripper command.
"""

from __future__ import annotations

import os
import shutil
import tempfile
from pathlib import Path

import numpy as np

from ..errors import InputError

TRAJECTORY = "trajectory_msgs/msg/JointTrajectory"
GRIPPER = "sensor_msgs/msg/JointState"
BAG_VERSION = 8                       # rosbag2 metadata version 8: read by Humble and later


def arm_topic(side: str | None) -> str:
    return "/robot/limbs/follow_joint_trajectory" if side is None else f"/robot/limb/{side}/follow_joint_trajectory"


def gripper_topic(side: str) -> str:
    return f"/robot/end_effector/{side}_gripper/command"


def _time(ns: int) -> dict:
    sec, nanosec = divmod(int(ns), 10 ** 9)
    return {"sec": sec, "nanosec": nanosec}


def _ns(seconds: float) -> int:
    return int(round(seconds * 1e9))


def messages(export) -> list[tuple[str, str, int, dict]]:
    """``(topic, type, log time ns, message)`` of an :class:`~dualarm_cli.export.Export`, in log-time order: the
    trajectories (one per group, all stamped with the start time), then the gripper commands at the start time
    plus their time in the motion. Messages are plain dicts of the ROS field names."""
    s, out = export.samples, []
    for group in export.groups:
        cols = list(group.columns)
        points = [{"positions": s.q[k, cols].tolist(), "velocities": s.qd[k, cols].tolist(),
                   "accelerations": s.qdd[k, cols].tolist() if export.accelerations else [],
                   "effort": [], "time_from_start": _time(_ns(s.t[k] - s.t[0]))} for k in range(len(s.t))]
        out.append((arm_topic(group.side), TRAJECTORY, export.start_ns,
                    {"header": {"stamp": _time(export.start_ns), "frame_id": ""},
                     "joint_names": [export.names[c] for c in cols], "points": points}))
    for e in export.events:
        stamp = export.start_ns + _ns(e.t - s.t[0])
        out.append((gripper_topic(e.side), GRIPPER, stamp,
                    {"header": {"stamp": _time(stamp), "frame_id": ""}, "name": [export.names[c] for c in e.columns],
                     "position": list(e.values), "velocity": [], "effort": []}))
    return sorted(out, key=lambda m: m[2])


def write_yaml(export, path: Path) -> None:
    """A YAML stream, one document per message: ``{topic, type, message}`` with ``message`` as ``ros2 topic pub``
    takes it (``{trajectory: message}`` is the goal of a ``control_msgs/action/FollowJointTrajectory``)."""
    path.write_text(yaml_text([{"topic": t, "type": ty, "message": m} for t, ty, _, m in messages(export)]),
                    encoding="utf-8")


def yaml_text(documents: list) -> str:
    """``documents`` as a YAML stream written by PyYAML, the parser of ``ros2 topic pub`` (YAML 1.1: ruamel's 1.2
    writer wrote 2e-05, which 1.1 reads as a string; PyYAML writes 2.0e-05), with libyaml's emitter where it is built
    (the demo plan's stream in 0.3 s of CPU instead of ruamel's pure-Python 2.6 s)."""
    import yaml

    dumper = getattr(yaml, "CSafeDumper", yaml.SafeDumper)
    return yaml.dump_all(documents, Dumper=dumper, default_flow_style=None)


def _typed(store, typename: str, value):
    """A rosbags message object of ``typename`` from its dict (float64[] fields as numpy arrays)."""
    from rosbags.interfaces import Nodetype

    cls = store.types[typename]
    fields = {}
    for name, (kind, detail) in store.fielddefs[typename][1]:
        v = value[name]
        if kind == Nodetype.NAME:                           # a nested message: detail is its type name
            fields[name] = _typed(store, detail, v)
        elif kind == Nodetype.SEQUENCE and detail[0][0] == Nodetype.NAME:
            fields[name] = [_typed(store, detail[0][1], item) for item in v]
        elif kind == Nodetype.SEQUENCE and detail[0][1][0] == "float64":
            fields[name] = np.asarray(v, dtype=np.float64)
        else:
            fields[name] = v
    return cls(**fields)


def storage_for(path: Path, storage: str | None) -> str:
    """``sqlite3`` or ``mcap``: ``storage`` when given, else from the name (``.mcap`` -> mcap, otherwise sqlite3)."""
    if storage is not None:
        return storage
    return "mcap" if path.suffix == ".mcap" else "sqlite3"


def write_bag(export, out: Path, storage: str) -> None:
    """A rosbag2 folder at ``out``, written beside it under a temporary name and renamed into place (an existing
    bag folder there is replaced only when the new one is complete)."""
    from rosbags.rosbag2 import StoragePlugin, Writer
    from rosbags.typesys import Stores, get_typestore

    out = Path(out).absolute()
    if out.exists() and not (out / "metadata.yaml").is_file():
        raise InputError(f"--out {out}: exists and is not a rosbag2 folder; choose another path")
    if not out.parent.is_dir():
        raise InputError(f"--out {out}: folder {out.parent} does not exist; create it or choose another path")
    store = get_typestore(Stores.ROS2_HUMBLE)
    plugin = StoragePlugin.MCAP if storage == "mcap" else StoragePlugin.SQLITE3
    work = Path(tempfile.mkdtemp(prefix=f".{out.name}.", dir=out.parent))
    try:
        staged = work / out.name
        with Writer(staged, version=BAG_VERSION, storage_plugin=plugin) as writer:
            connections = {}
            for topic, typename, stamp, message in messages(export):
                if topic not in connections:
                    connections[topic] = writer.add_connection(topic, typename, typestore=store)
                data = store.serialize_cdr(_typed(store, typename, message), typename)
                writer.write(connections[topic], stamp, data)
        old = work / "old"
        if out.exists():
            os.replace(out, old)
        os.replace(staged, out)
    except OSError as exc:
        raise InputError(f"--out {out}: writing failed ({exc.strerror or exc}); check free space and permissions") \
            from None
    finally:
        shutil.rmtree(work, ignore_errors=True)

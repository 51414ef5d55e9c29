"""The fixed-rate table of an export as CSV or npz (docs/contract.md, "dualarm export")."""

from __future__ import annotations

import io
import zipfile
from pathlib import Path

import numpy as np

from ..io.robotfile import SIDES


def event_column(export) -> list[str]:
    """Per sample: the gripper commands issued since the previous sample (``grasp:right``, ``release:left``, joined by
    ``;``), at the first sample at or after each command's time; empty elsewhere."""
    t = export.samples.t
    cells = [[] for _ in t]
    for e in export.events:
        k = min(int(np.searchsorted(t, e.t - 1e-9)), len(t) - 1)
        cells[k].append(f"{e.action}:{e.side}")
    return [";".join(c) for c in cells]


# the npz's per-joint arrays and the CSV's column prefix of each (``pos.<joint>``); the widths' columns ``width.<side>``
RATES = (("positions", "pos"), ("velocities", "vel"), ("accelerations", "acc"))
WIDTH = "width"


def header(export) -> list[str]:
    return (["t"] + [f"{prefix}.{n}" for _, prefix in RATES for n in export.names] + [f"{WIDTH}.{s}" for s in SIDES]
            + ["event"])


def write_csv(export, path: Path) -> None:
    """One header line (:func:`header`), then one line per sample; numbers as Python's shortest exact repr."""
    s, events = export.samples, event_column(export)
    lines = [",".join(header(export))]
    widths = np.column_stack([export.widths[side] for side in SIDES])
    for k in range(len(s.t)):
        numbers = [float(s.t[k])] + s.q[k].tolist() + s.qd[k].tolist() + s.qdd[k].tolist() + widths[k].tolist()
        lines.append(",".join(map(repr, numbers)) + "," + events[k])
    path.write_text("\n".join(lines) + "\n", encoding="utf-8")


def write_npz(export, path: Path) -> None:
    """``numpy.load`` reads it: ``t`` (M,), ``positions``/``velocities``/``accelerations`` (M, nq), ``joint_names``
    (nq,), ``widths`` (M, 2) by ``sides``, ``event`` (M,) as the CSV's column, and the commands one by one
    (``event_t``, ``event_side``, ``event_action``, ``event_width``). Written without the zip's clock, so the same
    export gives the same bytes."""
    s = export.samples
    arrays = {"t": s.t, **dict(zip((key for key, _ in RATES), (s.q, s.qd, s.qdd))),
              "joint_names": np.array(export.names), "sides": np.array(SIDES),
              "widths": np.column_stack([export.widths[side] for side in SIDES]),
              "event": np.array(event_column(export)),
              "event_t": np.array([e.t for e in export.events], dtype=float),
              "event_side": np.array([e.side for e in export.events], dtype="<U5"),
              "event_action": np.array([e.action for e in export.events], dtype="<U7"),
              "event_width": np.array([e.width for e in export.events], dtype=float)}
    with zipfile.ZipFile(path, "w", compression=zipfile.ZIP_DEFLATED) as archive:
        for name, value in arrays.items():
            buffer = io.BytesIO()
            np.lib.format.write_array(buffer, np.ascontiguousarray(value), allow_pickle=False)
            info = zipfile.ZipInfo(f"{name}.npy", date_time=(1980, 1, 1, 0, 0, 0))
            info.compress_type = zipfile.ZIP_DEFLATED
            archive.writestr(info, buffer.getvalue())

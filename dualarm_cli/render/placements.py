"""Reading the placements ``dualarm show`` draws: the JSON Lines of ``dualarm plan-place`` (CONTRACT.md).

Databases are read by ``db.hdf5`` and plans by ``show.PlanFile`` (with ``planning.plan.plan_from_json``).
"""

from __future__ import annotations

import json
from pathlib import Path
from typing import NamedTuple

import numpy as np

from ..errors import InputError
from ..io.meshes import check_readable_file
from ..poses import pose_from_json


class PlacementRecord(NamedTuple):
    """One line of ``dualarm plan-place``: ``T_world_object`` (4, 4), distance (m), stability
    margin (m, NaN if absent) and ``contact_points`` (K, 3) world m."""

    T_world_object: np.ndarray
    distance: float
    stability_margin: float
    contact_points: np.ndarray


def read_placements(path: Path, top: int) -> tuple[PlacementRecord, ...]:
    """The first ``top`` placements of a ``dualarm plan-place`` output file (JSON Lines)."""
    path = check_readable_file(Path(path), "--placements")
    where = f"--placements {path}"
    records = []
    try:
        lines = path.read_text(encoding="utf-8").splitlines()
    except UnicodeDecodeError:
        raise InputError(f"{where}: not UTF-8 text; give the output of `dualarm plan-place`") from None
    for number, line in enumerate(lines, start=1):
        if not line.strip():
            continue
        try:
            entry = json.loads(line)
        except json.JSONDecodeError as exc:
            raise InputError(f"{where}: line {number} is not JSON ({exc.msg}); give the output of `dualarm plan-place`") from None
        if isinstance(entry, dict) and entry.get("status") == "no_plan":
            raise InputError(f"{where}: holds no placement (no_plan: {entry.get('reason', '')}); nothing to show")
        if not isinstance(entry, dict) or "pose" not in entry:
            raise InputError(f"{where}: line {number} has no \"pose\"; give the output of `dualarm plan-place`")
        try:
            contacts = np.asarray(entry.get("contact_points", []), dtype=float).reshape(-1, 3)
            distance, margin = float(entry.get("distance", np.nan)), float(entry.get("stability_margin", np.nan))
        except (TypeError, ValueError):
            raise InputError(f"{where}: line {number}: contact_points must be [[x, y, z], ...] and distance, "
                             "stability_margin numbers; give the output of `dualarm plan-place`") from None
        records.append(PlacementRecord(pose_from_json(entry["pose"], f"{where}: line {number} pose"),
                                       distance, margin, contacts))
        if len(records) == top:
            break
    if not records:
        raise InputError(f"{where}: is empty; give the output of `dualarm plan-place`")
    return tuple(records)

"""Reading what ``dualarm show`` draws: plan JSON, placement JSON Lines, grasps of a database.

Formats are those of CONTRACT.md; every malformed entry raises :class:`InputError`
naming the file, the entry and the fix.
"""

from __future__ import annotations

import json
from pathlib import Path
from typing import Any, NamedTuple

import h5py
import numpy as np

from ..errors import InputError
from ..io.meshes import check_readable_file
from ..poses import pose_from_json


class PlanRobot(NamedTuple):
    """The plan's ``robot`` entry: absolute URDF path and the folders its ``package://`` URIs resolve in."""

    name: str
    urdf: Path
    package_dirs: tuple[Path, ...]


class PlanFixture(NamedTuple):
    """A fixture of the plan's scene: ``mesh`` (absolute path) times ``scale`` at ``T_world_fixture`` (4, 4)."""

    name: str
    mesh: Path
    scale: float
    T_world_fixture: np.ndarray


class PlanStep(NamedTuple):
    """A key posture: ``T_world_object`` (4, 4), the holding arms (sides) and ``q`` by joint name."""

    name: str
    T_world_object: np.ndarray
    holding: tuple[str, ...]
    q: dict[str, float]


class PlanFile(NamedTuple):
    """A plan of ``dualarm plan-pickplace`` (CONTRACT.md), as far as drawing it needs."""

    path: Path
    strategy: str
    robot: PlanRobot
    object_mesh: Path
    object_scale: float
    fixtures: tuple[PlanFixture, ...]
    steps: tuple[PlanStep, ...]


class PlacementRecord(NamedTuple):
    """One line of ``dualarm plan-place``: ``T_world_object`` (4, 4), distance (m), stability
    margin (m, NaN if absent) and ``contact_points`` (K, 3) world m."""

    T_world_object: np.ndarray
    distance: float
    stability_margin: float
    contact_points: np.ndarray


class GraspSet(NamedTuple):
    """Grasps of one hand, best first: ``T_object_tool`` (N, 4, 4) and jaw ``width`` (N,) m."""

    side: str
    T_object_tool: np.ndarray
    width: np.ndarray


def read_plan(path: Path) -> PlanFile:
    """Read and check a plan JSON file."""
    path = check_readable_file(Path(path), "PLAN")
    where = f"plan {path}"
    try:
        data = json.loads(path.read_text())
    except (json.JSONDecodeError, UnicodeDecodeError) as exc:
        raise InputError(f"{where}: not a JSON file ({exc}); give the output of `dualarm plan-pickplace`") from None
    if not isinstance(data, dict):
        raise InputError(f"{where}: expected a JSON object (the output of `dualarm plan-pickplace`)")
    if data.get("status") != "ok":
        raise InputError(f"{where}: status is {data.get('status')!r} ({data.get('reason', 'no reason given')}); "
                         "only a plan with status \"ok\" has postures to show")
    robot = _get(data, "robot", dict, where)
    plan_robot = PlanRobot(name=str(robot.get("name", "robot")),
                           urdf=_file(_get(robot, "urdf", str, f"{where}: robot"), f"{where}: robot urdf"),
                           package_dirs=tuple(Path(p) for p in _get(robot, "package_dirs", list, f"{where}: robot")))
    obj = _get(data, "object", dict, where)
    scene = _get(data, "scene", dict, where)
    fixtures = tuple(_fixture(f, i, where) for i, f in enumerate(_get(scene, "fixtures", list, f"{where}: scene")))
    steps = tuple(_step(s, i, where) for i, s in enumerate(_get(data, "steps", list, where)))
    if not steps:
        raise InputError(f"{where}: has no steps; nothing to show")
    return PlanFile(path=path, strategy=str(data.get("strategy", "")), robot=plan_robot,
                    object_mesh=_file(_get(obj, "mesh", str, f"{where}: object"), f"{where}: object mesh"),
                    object_scale=_scale(obj.get("scale", 1.0), f"{where}: object"),
                    fixtures=fixtures, steps=steps)


def _step(entry: Any, index: int, where: str) -> PlanStep:
    where = f"{where}: step {index + 1}"
    if not isinstance(entry, dict):
        raise InputError(f"{where}: expected a JSON object with name, object_pose, holding and q")
    q = _get(entry, "q", dict, where)
    bad = [k for k, v in q.items() if isinstance(v, bool) or not isinstance(v, (int, float)) or not np.isfinite(v)]
    if bad:
        raise InputError(f"{where}: q of {', '.join(bad)} is not a finite number")
    holding = entry.get("holding", {})
    if not isinstance(holding, dict) or not set(holding) <= {"right", "left"}:
        raise InputError(f"{where}: holding must be an object with keys among \"right\" and \"left\"")
    return PlanStep(name=str(entry.get("name", f"step {index + 1}")),
                    T_world_object=pose_from_json(entry.get("object_pose"), f"{where}: object_pose"),
                    holding=tuple(side for side in ("right", "left") if side in holding),
                    q={str(k): float(v) for k, v in q.items()})


def _fixture(entry: Any, index: int, where: str) -> PlanFixture:
    where = f"{where}: scene fixture {index + 1}"
    if not isinstance(entry, dict):
        raise InputError(f"{where}: expected a JSON object with name, mesh, scale and pose")
    return PlanFixture(name=str(entry.get("name", f"fixture {index + 1}")),
                       mesh=_file(_get(entry, "mesh", str, where), f"{where}: mesh"),
                       scale=_scale(entry.get("scale", 1.0), where),
                       T_world_fixture=pose_from_json(entry.get("pose"), f"{where}: pose"))


def read_placements(path: Path, top: int) -> tuple[PlacementRecord, ...]:
    """The first ``top`` placements of a ``dualarm plan-place`` output file (JSON Lines)."""
    path = check_readable_file(Path(path), "--placements")
    where = f"--placements {path}"
    records = []
    for number, line in enumerate(path.read_text().splitlines(), start=1):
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
        contacts = np.asarray(entry.get("contact_points", []), dtype=float).reshape(-1, 3)
        records.append(PlacementRecord(pose_from_json(entry["pose"], f"{where}: line {number} pose"),
                                       float(entry.get("distance", np.nan)),
                                       float(entry.get("stability_margin", np.nan)), contacts))
        if len(records) == top:
            break
    if not records:
        raise InputError(f"{where}: is empty; give the output of `dualarm plan-place`")
    return tuple(records)


def read_grasps(path: Path, side: str) -> GraspSet:
    """``/grasps/<side>/T_object_tool`` and ``width`` of an object database (CONTRACT.md)."""
    with h5py.File(path, "r") as f:
        group = f.get(f"/grasps/{side}")
        if group is None or "T_object_tool" not in group or "width" not in group:
            raise InputError(f"DB {path}: has no /grasps/{side} (a database built before grasps existed?); "
                             "rebuild it with `dualarm build-db --object ...` or drop --grasps")
        return GraspSet(side, np.asarray(group["T_object_tool"][()], dtype=float),
                        np.asarray(group["width"][()], dtype=float))


def _get(table: dict, key: str, kind: type, where: str) -> Any:
    if key not in table:
        raise InputError(f"{where}: lacks {key!r}; give the output of `dualarm plan-pickplace`")
    value = table[key]
    if not isinstance(value, kind):
        raise InputError(f"{where}: {key!r} must be a JSON {kind.__name__.replace('dict', 'object').replace('list', 'array')}")
    return value


def _file(text: str, what: str) -> Path:
    path = Path(text)
    if not path.is_absolute():
        raise InputError(f"{what} {text}: plan paths must be absolute (CONTRACT.md); regenerate the plan")
    return check_readable_file(path, what)


def _scale(value: Any, where: str) -> float:
    if isinstance(value, bool) or not isinstance(value, (int, float)) or not np.isfinite(value) or value <= 0:
        raise InputError(f"{where}: scale {value!r} must be a positive number")
    return float(value)

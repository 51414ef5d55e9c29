"""Scene files (docs/contract.md, "Scene file"): a robot and static fixtures placed in the world.

```toml
robot = "baxter"                          # name or path, as --robot (a path is relative to this file)

[[fixture]]
name = "table"
mesh = "../objects/fixtures/table.stl"    # relative to this scene file
scale = 1.0                               # optional, multiplies the mesh's coordinates
pose = { xyz = [0.8, 0.0, -0.18], quat_xyzw = [0.0, 0.0, 0.0, 1.0] }
db = "../databases/table_env.h5"          # optional prebuilt environment database

[clearance]                               # optional: the planner's margins (m) by class, docs/clearance.md
robot_fixture = 0.010
hand_hand = 0.003
```

Only the file's own structure is checked here: the meshes must exist (they are loaded
and validated by :func:`dualarm_cli.io.meshes.load_mesh` when needed), a named ``db``
need not exist yet (the command that reads it reports a missing one).
"""

from __future__ import annotations

import math
from dataclasses import dataclass
from pathlib import Path
from typing import Any

import numpy as np

from ..errors import InputError
from ..params import CLEARANCE_CLASSES, ClearanceParams
from ..poses import pose_from_json, rotation_angle
from .files import check_readable_file, resolved
from .tomlfile import read_toml_file
from .robotfile import ROBOTS_DIR, robot_file_path

DEFAULT_ROBOT = "baxter"
_SCENE_KEYS = {"robot", "fixture", "clearance"}
_FIXTURE_KEYS = {"name", "mesh", "scale", "pose", "db"}


@dataclass(frozen=True)
class Fixture:
    """A static obstacle: ``mesh`` (absolute path) scaled by ``scale``, placed at ``T_world_fixture`` (4, 4), metres."""

    name: str
    mesh: Path
    scale: float
    T_world_fixture: np.ndarray
    db: Path | None


@dataclass(frozen=True)
class Scene:
    """A parsed scene file: its absolute ``path``, the robot (a name or an absolute path), its fixtures in order and
    the planner's clearance margins (its ``[clearance]`` table over the defaults)."""

    path: Path
    robot: str
    fixtures: tuple[Fixture, ...]
    clearance: ClearanceParams = ClearanceParams()


def load_scene(path: Path | str) -> Scene:
    """Read a scene TOML; every malformed entry raises :class:`InputError` naming the file, the fixture and the fix."""
    data, path = read_toml_file(path, "scene file")
    where = f"scene file {path}"
    _reject_unknown(data, _SCENE_KEYS, where)
    robot = _robot(data.get("robot", DEFAULT_ROBOT), path, where)
    entries = data.get("fixture", [])
    if not isinstance(entries, list) or not all(isinstance(e, dict) for e in entries):
        raise InputError(f"{where}: 'fixture' must be an array of tables; write each fixture as a [[fixture]] section")
    fixtures = tuple(_fixture(entry, i, path) for i, entry in enumerate(entries))
    names = [f.name for f in fixtures]
    for name in names:
        if names.count(name) > 1:
            raise InputError(f"{where}: fixture name {name!r} is used {names.count(name)} times; give each fixture a unique name")
    return Scene(path=path, robot=robot, fixtures=fixtures, clearance=_clearance(data.get("clearance", {}), where))


def _clearance(table: Any, where: str) -> ClearanceParams:
    """The ``[clearance]`` table: margins (m, finite, >= 0) by class name; the others keep their defaults."""
    where = f"{where}: [clearance]"
    if not isinstance(table, dict):
        raise InputError(f"{where} must be a table of margins in metres, e.g. [clearance] robot_fixture = 0.01")
    _reject_unknown(table, set(CLEARANCE_CLASSES), where)
    values = {}
    for name, value in table.items():
        if isinstance(value, bool) or not isinstance(value, (int, float)) or not math.isfinite(value) or value < 0:
            raise InputError(f"{where}: {name} = {value!r}; give a margin in metres, a number >= 0 (0: contact only)")
        if value > 0.1:
            raise InputError(f"{where}: {name} = {value!r} m is over 0.1 m; margins are in metres (0.01 is 10 mm)")
        values[ClearanceParams.field_of(name)] = float(value)
    return ClearanceParams(**values)


def _robot(value: Any, scene_path: Path, where: str) -> str:
    """The robot name, or its path made absolute against the scene file's folder."""
    if not isinstance(value, str) or not value:
        raise InputError(f"{where}: robot = {value!r}; give a robot name such as \"baxter\" or a path to its TOML file")
    candidate = robot_file_path(value)
    is_path = candidate != ROBOTS_DIR / f"{value}.toml"
    if is_path:
        candidate = (scene_path.parent / candidate).resolve()
    if not candidate.is_file():
        known = ", ".join(sorted(p.stem for p in ROBOTS_DIR.glob("*.toml")))
        raise InputError(f"{where}: robot {value!r}: no robot description at {candidate}; give a path "
                         f"(relative to the scene file) to a robot TOML file or one of: {known}")
    return str(candidate) if is_path else value


def _fixture(entry: dict, index: int, scene_path: Path) -> Fixture:
    name = entry.get("name")
    label = f"fixture {name!r}" if isinstance(name, str) and name else f"fixture #{index + 1}"
    where = f"scene file {scene_path}: {label}"
    if not isinstance(name, str) or not name:
        raise InputError(f"{where}: needs a name = \"...\" (a non-empty string)")
    _reject_unknown(entry, _FIXTURE_KEYS, where)
    for key in ("mesh", "pose"):
        if key not in entry:
            raise InputError(f"{where}: lacks {key!r}; every fixture needs name, mesh and pose")
    mesh = _relative_file(entry["mesh"], scene_path, f"{where}: mesh")
    if not mesh.exists():
        raise InputError(f"{where}: mesh {entry['mesh']!r} resolves to {mesh}, which does not exist; "
                         "give a path relative to the scene file")
    check_readable_file(mesh, f"{where}: mesh")
    scale = entry.get("scale", 1.0)
    if isinstance(scale, bool) or not isinstance(scale, (int, float)) or not math.isfinite(scale) or scale <= 0:
        raise InputError(f"{where}: scale = {scale!r}; give a positive number (1.0 for a mesh in metres)")
    T_world_fixture = pose_from_json(entry["pose"], f"{where}: pose")
    T_world_fixture.setflags(write=False)
    db = _relative_file(entry["db"], scene_path, f"{where}: db") if "db" in entry else None
    return Fixture(name=name, mesh=mesh, scale=float(scale), T_world_fixture=T_world_fixture, db=db)


def _relative_file(value: Any, scene_path: Path, where: str) -> Path:
    if not isinstance(value, str) or not value:
        raise InputError(f"{where} = {value!r}; give a file path (relative to the scene file) as a string")
    return resolved(scene_path.parent / value, where)


def _reject_unknown(table: dict, allowed: set[str], where: str) -> None:
    unknown = sorted(set(table) - allowed)
    if unknown:
        raise InputError(f"{where}: unknown key(s) {', '.join(map(repr, unknown))}; "
                         f"allowed: {', '.join(sorted(allowed))}")


def fixture_differences(theirs, scene: Scene, same_pose: float, whose: str) -> list[str]:
    """What differs between the fixtures ``theirs`` (of a plan or a document, called ``whose``) and ``scene``'s:
    a fixture missing on either side, one more than ``same_pose`` (m and rad) from the scene's pose, another
    mesh or scale. One comparison for every command that replays or judges a plan in a user's scene."""
    problems = []
    mine = {f.name: f for f in theirs}
    for fx in scene.fixtures:
        other = mine.pop(fx.name, None)
        if other is None:
            problems.append(f"fixture {fx.name!r} of the scene is not in the {whose}")
            continue
        dp = float(np.linalg.norm(fx.T_world_fixture[:3, 3] - other.T_world_fixture[:3, 3]))
        dr = float(rotation_angle(fx.T_world_fixture[:3, :3].T @ other.T_world_fixture[:3, :3]))
        if dp > same_pose or dr > same_pose:
            problems.append(f"fixture {fx.name!r} is {dp * 1000:.3f} mm and {dr:.4f} rad from where the scene has it")
        if Path(other.mesh).resolve() != Path(fx.mesh).resolve() or abs(other.scale - fx.scale) > 1e-12:
            problems.append(f"fixture {fx.name!r} is {other.mesh} x {other.scale:g} in the {whose}, "
                            f"{fx.mesh} x {fx.scale:g} in the scene")
    return problems + [f"fixture {name!r} of the {whose} is not in the scene" for name in mine]

"""Robot descriptions: ``robots/NAME.toml`` (see docs/contract.md) parsed into a :class:`RobotSpec`."""

from __future__ import annotations

import hashlib
import importlib.metadata
from dataclasses import dataclass
from pathlib import Path
from typing import Any

import numpy as np

from ..errors import InputError
from .tomlfile import read_toml_file



def _robots_dir() -> Path:
    """``robots/``: shipped inside the package by an install (package data, see setup.py), beside the package in a
    source checkout or an editable install."""
    package = Path(__file__).resolve().parents[1]
    installed = package / "robots"
    return installed if installed.is_dir() else package.parent / "robots"


ROBOTS_DIR = _robots_dir()
SIDES = ("right", "left")


@dataclass(frozen=True)
class GripperSpec:
    """A parallel-jaw gripper: finger joint ``i`` takes ``offset[i] + per_width[i] * width``.

    Widths (m) are between the finger pads; axes are unit vectors in the tool frame.
    ``pad_geometries`` names the two collision geometries (pinocchio names: link name, ``_``,
    index) whose facing surfaces are the pads, so that their distance is the jaw width.
    """

    finger_joints: tuple[str, ...]
    finger_offset: np.ndarray
    finger_per_width: np.ndarray
    min_width: float
    max_width: float
    closing_axis: np.ndarray
    approach_axis: np.ndarray
    pad_geometries: tuple[str, ...] = ()

    def finger_values(self, width: float) -> np.ndarray:
        """Finger joint values ``(len(finger_joints),)`` for a jaw width (m), clipped to the jaw range."""
        width = float(np.clip(width, self.min_width, self.max_width))
        return self.finger_offset + self.finger_per_width * width

    def opened(self, width: float | np.ndarray, margin: float) -> float | np.ndarray:
        """The jaw width (m) ``margin`` wider than a grasp's ``width`` (or widths), at most ``max_width``: the fingers'
        opening to approach the grasp, to let go of it, at a handover's open-hand check and in the graph's costs."""
        return np.minimum(width + margin, self.max_width)


@dataclass(frozen=True)
class ArmSpec:
    """One arm: its joints from shoulder to wrist, its tool frame and its gripper."""

    side: str
    joints: tuple[str, ...]
    tool_frame: str
    gripper: GripperSpec


@dataclass(frozen=True)
class RobotSpec:
    """A robot description file, resolved: absolute paths and a content hash.

    ``sha256`` covers the TOML file, the URDF and the SRDF, so a database built for one
    description is refused by another. ``acceleration_limits`` maps joint names to their
    largest acceleration (rad/s^2, m/s^2 for prismatic fingers) from the file's
    ``[acceleration_limits]`` table (the URDF has none); a joint not named there has none.
    """

    name: str
    path: Path
    sha256: str
    urdf: Path
    srdf: Path
    package_dirs: tuple[Path, ...]
    arms: dict[str, ArmSpec]
    home: dict[str, float]
    payload_kg: float
    acceleration_limits: dict[str, float]


def robot_file_path(name_or_path: str) -> Path:
    """``baxter`` -> ``robots/baxter.toml``; anything with a suffix or a slash is a path."""
    text = str(name_or_path)
    if text.endswith(".toml") or "/" in text:
        return Path(text)
    return ROBOTS_DIR / f"{text}.toml"


def load_robot_spec(name_or_path: str) -> RobotSpec:
    """Read and resolve a robot description (a name in ``robots/`` or a path to a TOML file)."""
    path = robot_file_path(name_or_path)
    if not path.is_file():
        known = sorted(p.stem for p in ROBOTS_DIR.glob("*.toml"))
        raise InputError(f"--robot {name_or_path}: no robot description at {path}; "
                         f"give a path to a TOML file or one of: {', '.join(known)}")
    data, path = read_toml_file(path, "robot description")
    where = f"robot description {path}"
    urdf = _resolve(data, "urdf", path, where)
    srdf = _resolve(data, "srdf", path, where)
    package_dirs = tuple(_resolve_ref(ref, path, f"{where}: package_dirs") for ref in data.get("package_dirs", []))
    arms_data = data.get("arms", {})
    arms = {}
    for side in SIDES:
        if not isinstance(arms_data, dict) or not isinstance(arms_data.get(side), dict):
            raise InputError(f"{where}: no [arms.{side}] table; a dual-arm robot needs both arms")
        arms[side] = _arm(side, arms_data[side], where)
    try:
        home = {str(k): float(v) for k, v in data.get("home", {}).items()}
        payload_kg = float(data.get("payload_kg", np.inf))
    except (AttributeError, TypeError, ValueError):
        raise InputError(f"{where}: [home] must map joint names to numbers (rad) and payload_kg be a number (kg)") from None
    acceleration_limits = _acceleration_limits(data.get("acceleration_limits", {}), where)
    digest = hashlib.sha256()
    for file in (path, urdf, srdf):
        digest.update(file.read_bytes())
    return RobotSpec(name=str(data.get("name", path.stem)), path=path, sha256=digest.hexdigest(),
                     urdf=urdf, srdf=srdf, package_dirs=package_dirs, arms=arms, home=home,
                     payload_kg=payload_kg, acceleration_limits=acceleration_limits)


def _acceleration_limits(table: Any, where: str) -> dict[str, float]:
    """The ``[acceleration_limits]`` table: joint name -> positive finite number."""
    if not isinstance(table, dict):
        raise InputError(f"{where}: [acceleration_limits] must map joint names to numbers (rad/s^2)")
    out = {}
    for name, value in table.items():
        if isinstance(value, bool) or not isinstance(value, (int, float)) or not np.isfinite(value) or value <= 0:
            raise InputError(f"{where}: [acceleration_limits] {name} = {value!r}; give a positive number (rad/s^2)")
        out[str(name)] = float(value)
    return out


def _arm(side: str, data: dict, where: str) -> ArmSpec:
    try:
        g = data["gripper"]
        gripper = GripperSpec(
            finger_joints=tuple(g["finger_joints"]),
            finger_offset=np.asarray(g["finger_offset"], dtype=float),
            finger_per_width=np.asarray(g["finger_per_width"], dtype=float),
            min_width=float(g["min_width"]), max_width=float(g["max_width"]),
            closing_axis=_unit(g.get("closing_axis", [0.0, 1.0, 0.0])),
            approach_axis=_unit(g.get("approach_axis", [0.0, 0.0, 1.0])),
            pad_geometries=tuple(g.get("pad_geometries", ())))
        arm = ArmSpec(side=side, joints=tuple(data["joints"]), tool_frame=str(data["tool_frame"]), gripper=gripper)
    except KeyError as exc:
        raise InputError(f"{where}: [arms.{side}] lacks {exc.args[0]!r}") from None
    except (TypeError, ValueError) as exc:
        raise InputError(f"{where}: [arms.{side}] has a value of the wrong type ({exc}); joints and finger_joints "
                         "are lists of names, widths and offsets numbers (m), axes three numbers") from None
    n = len(gripper.finger_joints)
    if gripper.finger_offset.shape != (n,) or gripper.finger_per_width.shape != (n,):
        raise InputError(f"{where}: [arms.{side}.gripper] needs one finger_offset and finger_per_width per finger joint")
    if not 0 <= gripper.min_width < gripper.max_width:
        raise InputError(f"{where}: [arms.{side}.gripper] needs 0 <= min_width < max_width")
    return arm


def _unit(v: Any) -> np.ndarray:
    v = np.asarray(v, dtype=float)
    norm = float(np.linalg.norm(v)) if v.shape == (3,) else 0.0
    if not np.isfinite(norm) or norm == 0.0:
        raise ValueError(f"axis {v.tolist()} is not a non-zero 3-vector")
    return v / norm


def _resolve(data: dict, key: str, toml_path: Path, where: str) -> Path:
    if key not in data:
        raise InputError(f"{where}: no {key!r} entry")
    resolved = _resolve_ref(data[key], toml_path, f"{where}: {key}")
    if not resolved.is_file():
        raise InputError(f"{where}: {key} resolves to {resolved}, which is not a file")
    return resolved


def _resolve_ref(ref: Any, toml_path: Path, where: str) -> Path:
    """A path relative to the TOML file, or ``{package = DIST, path = REL}`` inside a wheel's share folder."""
    if isinstance(ref, str):
        return (toml_path.parent / ref).resolve()
    if isinstance(ref, dict) and "package" in ref:
        try:
            dist = importlib.metadata.distribution(ref["package"])
        except importlib.metadata.PackageNotFoundError:
            raise InputError(f"{where}: package {ref['package']!r} is not installed; run `make install`") from None
        share = Path(str(dist.locate_file(f"cmeel.prefix/share/{ref['package']}")))
        return (share / ref.get("path", ".")).resolve()
    raise InputError(f"{where}: expected a relative path or {{package = ..., path = ...}}, got {ref!r}")

"""The field checks every reader of the contract's JSON uses (docs/contract.md).

Each takes the decoded JSON ``value`` and ``where`` (the field's name as the user sees it,
e.g. ``plan file /x/plan.json: steps[0].q``) and returns the checked value or raises
:class:`~dualarm_cli.errors.InputError` naming ``where``. Poses are read by
:func:`dualarm_cli.poses.pose_from_json`.
"""

from __future__ import annotations

import math
from pathlib import Path
from typing import Any

import numpy as np

from ..errors import InputError


def is_finite_number(value: Any) -> bool:
    """True for a finite int or float that is not a bool (JSON's ``true`` is not a number)."""
    return not isinstance(value, bool) and isinstance(value, (int, float)) and math.isfinite(value)


def finite(value: Any, where: str) -> float:
    """``value`` as a float if it is a finite number (not a bool)."""
    if not is_finite_number(value):
        raise InputError(f"{where}: expected a finite number, got {value!r}")
    return float(value)


def positive(value: Any, where: str) -> float:
    """``value`` as a float if it is a finite number > 0."""
    value = finite(value, where)
    if value <= 0:
        raise InputError(f"{where}: must be positive, got {value}")
    return value


def whole(value: Any, where: str, low: int = 0) -> int:
    """``value`` if it is an int (not a bool) >= ``low``."""
    if isinstance(value, bool) or not isinstance(value, int) or value < low:
        raise InputError(f"{where} must be a whole number >= {low}, got {value!r}")
    return value


def get(table: dict, key: str, where: str) -> Any:
    """``table[key]``; a missing key names the field."""
    if key not in table:
        raise InputError(f"{where}: lacks {key!r}; see docs/contract.md for the plan's fields")
    return table[key]


def table(value: Any, where: str) -> dict:
    """``value`` if it is a JSON object."""
    if not isinstance(value, dict):
        raise InputError(f"{where}: expected a JSON object, got {type(value).__name__}")
    return value


def array(value: Any, where: str) -> list:
    """``value`` if it is a JSON array."""
    if not isinstance(value, list):
        raise InputError(f"{where}: expected a JSON array, got {type(value).__name__}")
    return value


def flag(value: Any, where: str) -> bool:
    """``value`` if it is a JSON boolean; :class:`InputError` naming ``where`` otherwise."""
    if not isinstance(value, bool):
        raise InputError(f"{where}: expected true or false, got {value!r}")
    return value


def string(value: Any, where: str) -> str:
    """``value`` if it is a non-empty string."""
    if not isinstance(value, str) or not value:
        raise InputError(f"{where}: expected a non-empty string, got {value!r}")
    return value


def abs_path(value: Any, where: str) -> Path:
    """``value`` as a :class:`Path` if it is an absolute path (a plan names its files absolutely)."""
    path = Path(string(value, where))
    if not path.is_absolute():
        raise InputError(f"{where}: {value!r} is not an absolute path; a plan names its files by absolute paths")
    return path


def numbers(value: Any, n: int, where: str) -> np.ndarray:
    """An array (n,) of the ``n`` finite numbers of a JSON array."""
    items = array(value, where)
    if len(items) != n:
        raise InputError(f"{where}: expected {n} numbers, got {items!r}")
    return np.array([finite(v, where) for v in items])


def joint_map(value: Any, where: str) -> dict[str, float]:
    """A JSON object of joint values by name (rad, or m for fingers), each a finite number."""
    return {str(k): finite(v, f"{where}.{k}") for k, v in table(value, where).items()}

"""JSON documents (plans, motions, query lines, joint values): the one JSON reader of every input.

:func:`loads_json` refuses what Python's decoder would take but no answer can use: numbers no
64-bit float holds (``1`` and 400 zeros, ``1e400``, 5,000 digits), ``NaN`` and ``Infinity``
(not JSON), and nesting deeper than :data:`MAX_DEPTH`; :func:`read_json_file` also refuses a
path that is not a regular file and a file over :data:`MAX_BYTES`.
"""

from __future__ import annotations

import json
import math
import re
import sys
from pathlib import Path
from typing import Any

import numpy as np

from ..errors import InputError
from .files import check_readable_file

MAX_BYTES = 64 * 2**20    # a plan of the planner's is about 0.3 MB (databases/demo_plan.json); 200x its largest
MAX_DEPTH = 64            # arrays and objects inside each other; the contract's deepest document nests 6
MAX_INT_DIGITS = 19       # integers beyond 2^63 - 1 fit no index, seed or id of the contract


def loads_json(text: str, where: str, hint: str) -> Any:
    """The JSON value of ``text``, or :class:`InputError` naming ``where`` (the input), the key of a refused
    number (``steps[1].q.right_w1``) and ``hint`` (the fix)."""
    refused: list[_Refused] = []

    def integer(digits: str) -> Any:
        count = len(digits.lstrip("-"))
        if count > MAX_INT_DIGITS:
            return _refuse(refused, f"a number of {count} digits ({digits[:12]}...) is too large; numbers must fit "
                                    f"a 64-bit float (integers at most {MAX_INT_DIGITS} digits)")
        return int(digits)

    def number(digits: str) -> Any:
        value = float(digits)
        return value if math.isfinite(value) else \
            _refuse(refused, f"the number {digits[:24]} is too large for a 64-bit float")

    _check_depth(text, where, hint)
    try:
        value = json.loads(text, parse_int=integer, parse_float=number,
                           parse_constant=lambda name: _refuse(refused, f"{name} is not a JSON number; give finite "
                                                                        "numbers"))
    except json.JSONDecodeError as exc:
        raise InputError(f"{where}: malformed JSON ({exc.msg} at line {exc.lineno}); {hint}") from None
    except RecursionError:   # _check_depth bounds the nesting; a deep stack of the caller could still get here
        raise InputError(f"{where}: nested too deeply to read; {hint}") from None
    if refused:
        key = _key_of(value, refused[0])
        raise InputError(f"{where}: {f'{key}: ' if key else ''}{refused[0].why}; {hint}")
    return value


class _Refused:
    """A number the reader refuses, left in the decoded value to find its key."""

    def __init__(self, why: str):
        self.why = why


def _refuse(refused: list, why: str) -> _Refused:
    refused.append(_Refused(why))
    return refused[-1]


def _key_of(value: Any, target: _Refused, key: str = "") -> str | None:
    """The path (``a.b[2]``) of ``target`` in ``value``, or None."""
    if value is target:
        return key
    items = value.items() if isinstance(value, dict) else enumerate(value) if isinstance(value, list) else ()
    for name, item in items:
        found = _key_of(item, target, f"{key}[{name}]" if isinstance(value, list) else
                        f"{key}.{name}" if key else str(name))
        if found is not None:
            return found
    return None


def read_json_file(path: Path | str, what: str, hint: str) -> Any:
    """The decoded JSON in ``path`` (``-`` for stdin); :class:`InputError` naming ``what`` and ``hint`` otherwise."""
    if str(path) == "-":
        text, where = sys.stdin.read(MAX_BYTES + 1), f"{what} on stdin"
        if len(text) > MAX_BYTES:
            raise InputError(f"{where}: longer than {MAX_BYTES // 2**20} MiB; {hint}")
    else:
        path = check_readable_file(Path(path), what, max_bytes=MAX_BYTES)
        where = f"{what} {path}"
        try:
            text = path.read_text(encoding="utf-8")
        except UnicodeDecodeError:
            raise InputError(f"{where}: not UTF-8 text; {hint}") from None
    return loads_json(text, where, hint)


def _check_depth(text: str, where: str, hint: str) -> None:
    """:class:`InputError` if brackets outside strings nest deeper than :data:`MAX_DEPTH` (one vectorised pass)."""
    if text.count("[") + text.count("{") <= MAX_DEPTH:
        return
    codes = np.frombuffer(_STRING.sub("", text).encode("utf-8", "replace"), np.uint8)
    opens = (codes == ord("[")) | (codes == ord("{"))
    closes = (codes == ord("]")) | (codes == ord("}"))
    if np.cumsum(opens.astype(np.int64) - closes).max(initial=0) > MAX_DEPTH:
        raise InputError(f"{where}: arrays or objects nested more than {MAX_DEPTH} deep; no document of the "
                         f"contract nests so deep; {hint}")


_STRING = re.compile(r'"(?:[^"\\]|\\.)*"')   # a JSON string (its brackets are text, not nesting)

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
    """The JSON value of ``text``, or :class:`InputError` naming ``where`` (the input) and ``hint`` (the fix)."""
    def integer(digits: str) -> int:
        count = len(digits.lstrip("-"))
        if count > MAX_INT_DIGITS:
            raise InputError(f"{where}: a number of {count} digits ({digits[:12]}...) is too large; numbers must "
                             f"fit a 64-bit float (integers at most {MAX_INT_DIGITS} digits); {hint}")
        return int(digits)

    def number(digits: str) -> float:
        value = float(digits)
        if not math.isfinite(value):
            raise InputError(f"{where}: the number {digits[:24]} is too large for a 64-bit float; {hint}")
        return value

    def constant(name: str) -> None:
        raise InputError(f"{where}: {name} is not a JSON number; give finite numbers; {hint}")

    _check_depth(text, where, hint)
    try:
        return json.loads(text, parse_int=integer, parse_float=number, parse_constant=constant)
    except json.JSONDecodeError as exc:
        raise InputError(f"{where}: malformed JSON ({exc.msg} at line {exc.lineno}); {hint}") from None
    except RecursionError:   # _check_depth bounds the nesting; a deep stack of the caller could still get here
        raise InputError(f"{where}: nested too deeply to read; {hint}") from None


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

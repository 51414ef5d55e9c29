"""JSON documents (plans, motions) read from a file or from stdin (``-``)."""

from __future__ import annotations

import json
import sys
from pathlib import Path
from typing import Any

from ..errors import InputError
from .meshes import check_readable_file


def read_json_file(path: Path | str, what: str, hint: str) -> Any:
    """The decoded JSON in ``path`` (``-`` for stdin); :class:`InputError` naming ``what`` and ``hint`` otherwise."""
    if str(path) == "-":
        text, where = sys.stdin.read(), f"{what} on stdin"
    else:
        path = check_readable_file(Path(path), what)
        where = f"{what} {path}"
        try:
            text = path.read_text(encoding="utf-8")
        except UnicodeDecodeError:
            raise InputError(f"{where}: not UTF-8 text; {hint}") from None
    try:
        return json.loads(text)
    except json.JSONDecodeError as exc:
        raise InputError(f"{where}: malformed JSON ({exc.msg} at line {exc.lineno}); {hint}") from None

"""TOML files (scenes, robot descriptions, ``--params``): the one TOML reader of every input.

:func:`read_toml_file` refuses a path that is not a regular file (a FIFO would block), a file
over :data:`MAX_BYTES`, text that is not UTF-8 or not TOML, nesting too deep to read, and the
values TOML allows but no parameter can take: ``nan``, ``inf`` and integers no 64-bit float
holds as exactly (beyond 2^63). The message names the file and the key.
"""

from __future__ import annotations

import math
import tomllib
from pathlib import Path
from typing import Any

from ..errors import InputError
from .files import check_readable_file

MAX_BYTES = 4 * 2**20      # the shipped scenes and robots are under 4 kB
MAX_INT = 2**63 - 1


def read_toml_file(path: Path | str, what: str) -> tuple[dict, Path]:
    """The table of TOML file ``path`` and the path resolved; :class:`InputError` naming ``what`` and the file."""
    path = check_readable_file(Path(path), what, max_bytes=MAX_BYTES)
    where = f"{what} {path}"
    try:
        data = tomllib.loads(path.read_text(encoding="utf-8"))
    except UnicodeDecodeError:
        raise InputError(f"{where}: not UTF-8 text; save it as UTF-8") from None
    except tomllib.TOMLDecodeError as exc:
        raise InputError(f"{where}: malformed TOML ({exc}); fix the syntax") from None
    except ValueError:   # tomllib's int() of more digits than Python converts (4300)
        raise InputError(f"{where}: an integer of thousands of digits; numbers must fit a 64-bit float") from None
    except RecursionError:
        raise InputError(f"{where}: arrays or tables nested too deeply to read; no parameter nests more than "
                         "one array deep") from None
    _check_values(data, "", where)
    return data, path


def _check_values(value: Any, key: str, where: str) -> None:
    """:class:`InputError` at the first ``nan``, ``inf`` or integer beyond :data:`MAX_INT` under ``value``."""
    if isinstance(value, dict):
        for name, item in value.items():
            _check_values(item, f"{key}.{name}" if key else str(name), where)
    elif isinstance(value, list):
        for k, item in enumerate(value):
            _check_values(item, f"{key}[{k}]", where)
    elif isinstance(value, float) and not math.isfinite(value):
        raise InputError(f"{where}: {key} = {value}; give a finite number (not NaN or an infinity)")
    elif isinstance(value, int) and not isinstance(value, bool) and abs(value) > MAX_INT:
        raise InputError(f"{where}: {key} = an integer of about {int(value.bit_length() * 0.30103) + 1} digits; it must be at most "
                         f"2^63 - 1 (and within the range the parameter's message gives)")

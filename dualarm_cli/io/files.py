"""Output files: checked before the work starts, written atomically when it is done."""

from __future__ import annotations

import contextlib
import os
import tempfile
from pathlib import Path
from typing import Iterator

from ..errors import InputError


def check_writable(path: Path | str, what: str = "--out") -> Path:
    """``path`` resolved, or an InputError naming ``what`` if it is a folder, its folder is missing, or not writable."""
    path = Path(path)
    if path.is_dir():
        raise InputError(f"{what} {path}: is a directory; give a file name such as {path / 'part.h5'}")
    folder = path.parent if str(path.parent) else Path(".")
    if not folder.is_dir():
        raise InputError(f"{what} {path}: folder {folder} does not exist; create it or choose another path")
    if not os.access(folder, os.W_OK | os.X_OK) or (path.exists() and not os.access(path, os.W_OK)):
        raise InputError(f"{what} {path}: cannot write there (permission denied); choose a writable path")
    return path.resolve()


@contextlib.contextmanager
def atomic_output(path: Path | str, what: str = "--out") -> Iterator[Path]:
    """Yield a temporary path beside ``path``; when the block ends, rename it onto ``path``.

    An interrupted or failed write (Ctrl-C, kill, full disk) leaves the old file or none:
    the temporary file is removed, and an OSError becomes an InputError naming ``what``.
    The file gets the usual mode (0666 less the umask), not mkstemp's owner-only one.
    """
    path = check_writable(path, what)
    fd, tmp_name = tempfile.mkstemp(prefix=f".{path.name}.", suffix=".tmp", dir=path.parent)
    os.close(fd)
    tmp = Path(tmp_name)
    try:
        yield tmp
        os.chmod(tmp, 0o666 & ~_umask())
        os.replace(tmp, path)
    except BaseException as exc:
        tmp.unlink(missing_ok=True)
        if isinstance(exc, OSError):
            raise InputError(f"{what} {path}: writing failed ({exc.strerror or exc}); "
                             "check free space and permissions") from None
        raise


def _umask() -> int:
    mask = os.umask(0)
    os.umask(mask)
    return mask

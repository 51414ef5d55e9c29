"""Output files: checked before the work starts, written atomically when it is done."""

from __future__ import annotations

import contextlib
import os
import re
import stat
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
    _refuse_special_file(path, what)
    return path.resolve()


def _refuse_special_file(path: Path, what: str) -> None:
    """An InputError if ``path`` exists (through any links) and is not a regular file: a FIFO, a device or a
    socket would be replaced by a regular file by the atomic rename, which is never what its owner meant."""
    try:
        mode = os.stat(path).st_mode
    except OSError:
        return
    if not stat.S_ISREG(mode):
        kind = ("a FIFO" if stat.S_ISFIFO(mode) else "a device" if stat.S_ISCHR(mode) or stat.S_ISBLK(mode)
                else "a socket" if stat.S_ISSOCK(mode) else "not a regular file")
        raise InputError(f"{what} {path}: is {kind}, not a regular file; give the path of a file to write")


@contextlib.contextmanager
def atomic_output(path: Path | str, what: str = "--out") -> Iterator[Path]:
    """Yield a temporary path beside ``path``; when the block ends, rename it onto ``path``.

    An interrupted or failed write (Ctrl-C, kill, full disk) leaves the old file or none:
    the temporary file is removed, and an OSError becomes an InputError naming ``what``.
    The file gets the usual mode (0666 less the umask), not mkstemp's owner-only one.
    """
    path = check_writable(path, what)
    remove_stale_temporaries(path)
    fd, tmp_name = tempfile.mkstemp(prefix=f".{path.name}.{os.getpid()}.", suffix=".tmp", dir=path.parent)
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


def remove_stale_temporaries(path: Path) -> list[Path]:
    """Remove the temporary files beside ``path`` that a killed writer of it left (``kill -9`` or a power cut:
    no ``finally`` ran), and return them. Ours are named ``.NAME.PID.XXXXXXXX.tmp``; one is stale when it is
    the user's own and process PID is gone. A live writer's (a build running now) is left alone."""
    pattern = re.compile(rf"\.{re.escape(path.name)}\.(\d+)\.[A-Za-z0-9_]+\.tmp")
    removed = []
    with contextlib.suppress(OSError), os.scandir(path.parent) as entries:
        for entry in entries:
            match = pattern.fullmatch(entry.name)
            if match and entry.is_file(follow_symlinks=False) and entry.stat().st_uid == os.getuid() \
                    and not _alive(int(match.group(1))):
                with contextlib.suppress(OSError):
                    os.unlink(entry.path)
                    removed.append(Path(entry.path))
    return removed


def _alive(pid: int) -> bool:
    """Whether a process ``pid`` exists (one of another user's counts as alive)."""
    try:
        os.kill(pid, 0)
    except ProcessLookupError:
        return False
    except (PermissionError, OverflowError):
        return True
    return True


def _umask() -> int:
    mask = os.umask(0)
    os.umask(mask)
    return mask

"""Output files: checked before the work starts, written atomically when it is done; input files: checked to be
regular files before anything opens them."""

from __future__ import annotations

import contextlib
import errno
import os
import re
import stat
import tempfile
import time
from pathlib import Path
from typing import Iterator

from ..errors import InputError


def check_writable(path: Path | str, what: str = "--out") -> Path:
    """``path`` resolved, or an InputError naming ``what`` if it is a folder, its folder is missing, or not writable."""
    path = check_utf8_path(path, what)
    check_not_pseudo_filesystem(path, what)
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


OLD_TEMPORARY_AGE = 3600.0   # s: an old-style temporary file (no pid) untouched this long has no live writer


def remove_stale_temporaries(path: Path) -> list[Path]:
    """Remove the temporary files beside ``path`` that a killed writer of it left (``kill -9`` or a power cut:
    no ``finally`` ran), and return them. Ours are named ``.NAME.PID.XXXXXXXX.tmp``; one is stale when it is
    the user's own and process PID is gone. A live writer's (a build running now) is left alone. Writers before
    schema 5 named theirs ``.NAME.XXXXXXXX.tmp`` (mkstemp's 8 characters, no pid): such a file is stale when it is
    the user's own and nothing has written to it for :data:`OLD_TEMPORARY_AGE` (a writer fills its temporary file
    in seconds, at the end of a build, so a live one is never that old)."""
    name = re.escape(path.name)
    ours, old = re.compile(rf"\.{name}\.(\d+)\.[A-Za-z0-9_]+\.tmp"), re.compile(rf"\.{name}\.[a-z0-9_]{{8}}\.tmp")
    removed = []
    with contextlib.suppress(OSError), os.scandir(path.parent) as entries:
        for entry in entries:
            match = ours.fullmatch(entry.name)
            if not (match or old.fullmatch(entry.name)) or not entry.is_file(follow_symlinks=False):
                continue
            info = entry.stat(follow_symlinks=False)
            stale = not _alive(int(match.group(1))) if match else time.time() - info.st_mtime > OLD_TEMPORARY_AGE
            if stale and info.st_uid == os.getuid():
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


# Reading side: every input path is checked here before anything opens it.

_PSEUDO_FILESYSTEMS = (Path("/proc"), Path("/sys"))   # kernel interfaces, not places for a user's files


def path_text(path: Path | str) -> str:
    """``path`` as text that can always be printed: bytes that are not UTF-8 as ``\\xNN`` escapes."""
    return os.fsencode(path).decode("utf-8", "backslashreplace")


def check_utf8_path(path: Path | str, what: str) -> Path:
    """``path``, or an InputError naming ``what`` if its bytes are not UTF-8 (no JSON answer or message could name it)."""
    try:
        os.fsencode(path).decode("utf-8")
    except UnicodeDecodeError:
        raise InputError(f"{what} {path_text(path)}: its name is not UTF-8 text; rename the file "
                         "(or its folder) with UTF-8 characters") from None
    return Path(path)


def check_readable_file(path: Path | str, what: str, max_bytes: int | None = None) -> Path:
    """``path`` resolved if it is a regular file that can be read (and is at most ``max_bytes`` long), else an
    InputError naming ``what`` and the fix: missing, a symbolic link loop, a directory, a FIFO, a device or a
    socket (they would block or never end), a name that is not UTF-8, or unreadable. Nothing is opened before
    ``os.stat`` says it is a regular file, so a FIFO without a writer cannot hang the command."""
    path = check_utf8_path(path, what)
    try:
        info = os.stat(path)
    except OSError as exc:
        raise InputError(f"{what} {path}: {_stat_problem(exc)}") from None
    if stat.S_ISDIR(info.st_mode):
        raise InputError(f"{what} {path}: is a directory; give a file")
    if not stat.S_ISREG(info.st_mode):
        raise InputError(f"{what} {path}: not a regular file (a {_file_kind(info.st_mode)}); give a file on disk"
                         " (copy a stream to a file first)")
    if max_bytes is not None and info.st_size > max_bytes:
        raise InputError(f"{what} {path}: {info.st_size / 2**20:.1f} MiB, larger than the {max_bytes / 2**20:g} MiB "
                         "such a file can be; give the file the command wrote")
    try:
        with open(path, "rb"):
            pass
    except OSError as exc:
        raise InputError(f"{what} {path}: cannot be read ({exc.strerror}); check its permissions") from None
    return path.resolve()


def check_not_pseudo_filesystem(path: Path | str, what: str = "--out") -> None:
    """An InputError naming ``what`` if ``path`` lies under /proc or /sys (kernel interfaces, not files)."""
    resolved = Path(os.path.realpath(path))
    for root in _PSEUDO_FILESYSTEMS:
        if resolved == root or root in resolved.parents:
            raise InputError(f"{what} {path}: lies under /proc or /sys, the kernel's interfaces, not a place for "
                             "files; choose a path on a disk")


def _stat_problem(exc: OSError) -> str:
    if exc.errno == errno.ELOOP:
        return "a loop of symbolic links; point the link at a real file"
    if exc.errno in (errno.ENOENT, errno.ENOTDIR):
        return "no such file; check the path"
    return f"cannot be read ({exc.strerror}); check the path and its permissions"


def _file_kind(mode: int) -> str:
    kinds = ((stat.S_ISFIFO, "FIFO or pipe"), (stat.S_ISCHR, "character device"), (stat.S_ISBLK, "block device"),
             (stat.S_ISSOCK, "socket"))
    return next((name for test, name in kinds if test(mode)), "special file")


def resolved(path: Path | str, what: str) -> Path:
    """``path`` made absolute with its symbolic links followed, or an InputError naming ``what`` on a link loop."""
    try:
        return Path(path).resolve()
    except (RuntimeError, OSError):   # Python 3.11 raises RuntimeError on a loop
        raise InputError(f"{what} {path_text(path)}: a loop of symbolic links; point the link at a real file") from None

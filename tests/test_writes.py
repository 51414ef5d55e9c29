"""Writing outputs (issue 24): a temporary file that a writer killed with SIGKILL left is removed by the next write
of the same file, a live writer's is not, and an --out that names a FIFO or a device is refused, not replaced."""

import os
import signal
import stat
import subprocess
import sys
import textwrap

from conftest import OBJECTS, ROOT, assert_input_error, run_cli

TRAY = OBJECTS / "fixtures" / "tray.stl"

# A writer that opens the output's temporary file through atomic_output, writes into it and waits there: killed with
# SIGKILL, no `finally` runs, as when a build is killed while writing its database.
WRITER = textwrap.dedent("""
    import sys, time
    from dualarm_cli.io.files import atomic_output
    with atomic_output(sys.argv[1]) as tmp:
        tmp.write_bytes(b"half a database")
        print(tmp, flush=True)
        time.sleep(600)
""")


def start_writer(out):
    """A writer of ``out`` stopped mid-write, and the temporary file it holds."""
    writer = subprocess.Popen([sys.executable, "-c", WRITER, str(out)], stdout=subprocess.PIPE, text=True, cwd=ROOT,
                              env={**os.environ, "PYTHONPATH": str(ROOT)})
    tmp = writer.stdout.readline().strip()
    assert tmp, "the writer did not start"
    return writer, tmp


def test_a_temporary_file_left_by_kill_9_goes_at_the_next_build(tmp_path):
    out = tmp_path / "tray.h5"
    writer, tmp = start_writer(out)
    assert os.path.basename(tmp).startswith(f".tray.h5.{writer.pid}.")
    os.kill(writer.pid, signal.SIGKILL)
    assert writer.wait() == -signal.SIGKILL
    assert os.path.exists(tmp) and not out.exists()            # what the killed writer left: half a file beside
    result = run_cli("build-db", "--environment", TRAY, "--out", out)
    assert result.returncode == 0, result.stderr
    assert sorted(p.name for p in tmp_path.iterdir()) == ["tray.h5"]
    assert run_cli("inspect", out).returncode == 0


def test_a_live_writers_temporary_file_is_left_alone(tmp_path):
    out = tmp_path / "tray.h5"
    writer, tmp = start_writer(out)
    try:
        stranger = tmp_path / ".tray.h5.notapid.abcdefgh.tmp"   # not our name pattern: never ours to remove
        stranger.write_bytes(b"x")
        result = run_cli("build-db", "--environment", TRAY, "--out", out)
        assert result.returncode == 0, result.stderr
        assert os.path.exists(tmp) and stranger.exists()
    finally:
        writer.kill()
        writer.wait()


def test_an_out_that_is_a_fifo_or_a_device_is_refused(tmp_path):
    fifo = tmp_path / "out.h5"
    os.mkfifo(fifo)
    assert_input_error(run_cli("build-db", "--environment", TRAY, "--out", fifo), str(fifo), "FIFO",
                       "not a regular file")
    assert stat.S_ISFIFO(os.stat(fifo).st_mode)                 # still the FIFO, not a regular file
    link = tmp_path / "link.h5"
    link.symlink_to(fifo)
    assert_input_error(run_cli("build-db", "--environment", TRAY, "--out", link), "FIFO")
    assert_input_error(run_cli("build-db", "--environment", TRAY, "--out", "/dev/null"), "/dev/null", "a device")
    assert stat.S_ISCHR(os.stat("/dev/null").st_mode)
    db = tmp_path / "tray.h5"
    assert run_cli("build-db", "--environment", TRAY, "--out", db).returncode == 0
    assert_input_error(run_cli("show", db, "--out", fifo), "--out", "FIFO")
    assert_input_error(run_cli("show", db, "--out", tmp_path / "p.png", "--glb", "/dev/null"), "--glb", "a device")
    assert not (tmp_path / "p.png").exists()


def test_an_old_style_temporary_file_goes_only_when_no_writer_can_own_it(tmp_path):
    """Writers before schema 5 named their temporary file ``.NAME.XXXXXXXX.tmp`` (no pid): one untouched for more
    than OLD_TEMPORARY_AGE is removed by the next write; a fresh one (an old writer may still be filling it), another
    output's and a name of another pattern stay."""
    from dualarm_cli.io.files import OLD_TEMPORARY_AGE

    out = tmp_path / "tray.h5"
    stale, fresh = tmp_path / ".tray.h5.k3x_9q2a.tmp", tmp_path / ".tray.h5.m0v7zz1b.tmp"
    other, stranger = tmp_path / ".shelf.h5.k3x_9q2a.tmp", tmp_path / ".tray.h5.k3x9q2.tmp"   # 6 characters
    for path in (stale, fresh, other, stranger):
        path.write_bytes(b"half a database")
    old = os.stat(stale).st_mtime - OLD_TEMPORARY_AGE - 60
    for path in (stale, other, stranger):
        os.utime(path, (old, old))
    result = run_cli("build-db", "--environment", TRAY, "--out", out)
    assert result.returncode == 0, result.stderr
    assert sorted(p.name for p in tmp_path.iterdir()) == sorted(p.name for p in (out, fresh, other, stranger))
    os.utime(fresh, (old, old))                                   # an hour later, nothing has written to it
    assert run_cli("build-db", "--environment", TRAY, "--out", out).returncode == 0
    assert not fresh.exists() and other.exists() and stranger.exists()

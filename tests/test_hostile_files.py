"""Hostile input files through the CLI as a user gives them (issue 24, item 7: JSON and paths): numbers no float
holds, nesting 100,000 deep, /dev/zero, FIFOs without a writer, symlink loops, directories, path bytes that are not
UTF-8, --out under /proc: each exits 2 within seconds with one `Error:` line naming the input, never a traceback."""

import json
import os
import subprocess
import sys
import time

import pytest

from conftest import DEMO_SCENE, OBJECTS, ROOT, assert_input_error

HUGE = "1" + "0" * 400          # an integer no float holds
LONG = "7" * 5000               # more digits than Python converts by default
DEEP = "[" * 100_000 + "]" * 100_000


def run(*args, input=None, timeout=60):
    """``dualarm ARGS`` as a user runs it, and the seconds it took (a hang fails the test at ``timeout``)."""
    started = time.monotonic()
    r = subprocess.run([sys.executable, "-m", "dualarm_cli", *map(os.fsdecode, args)], capture_output=True,
                       text=True, input=input, cwd=ROOT, timeout=timeout)
    return r, time.monotonic() - started


@pytest.fixture(scope="module")
def motion_answer():
    """A real plan-motion answer (the right arm swung out, as in the README)."""
    r, _ = run("plan-motion", "--scene", DEMO_SCENE, "--start-q", "{}", "--goal-q", '{"right_s0": -0.6}', timeout=300)
    assert r.returncode == 0, r.stderr
    return json.loads(r.stdout)


@pytest.mark.parametrize("text, words", [
    ('{"status": "ok", "motion": ' + HUGE + "}", ["plan.json", "too large"]),
    ('{"status": "ok", "motion": ' + LONG + "}", ["plan.json", "5000 digits"]),
    ('{"status": "ok", "motion": 1e400}', ["plan.json", "too large"]),
    ('{"status": "ok", "motion": NaN}', ["plan.json", "NaN"]),
    ('{"a": ' + DEEP + "}", ["plan.json", "nested"]),
])
def test_check_refuses_json_no_float_holds(tmp_path, text, words):
    plan = tmp_path / "plan.json"
    plan.write_text(text)
    r, seconds = run("check", plan)
    assert_input_error(r, *words)
    assert seconds < 30


def test_check_refuses_a_plan_of_200000_motion_rows(tmp_path, motion_answer):
    segment = motion_answer["motion"]["segments"][0]
    segment["t"] = [k * 0.01 for k in range(200_000)]
    segment["q"] = [segment["q"][-1]] * 200_000
    plan = tmp_path / "plan.json"
    plan.write_text(json.dumps(motion_answer))
    r, seconds = run("check", plan)
    assert_input_error(r, "plan: motion", "200000 rows", "20000")
    assert seconds < 30


def test_start_q_and_queries_lines_refuse_huge_numbers(tmp_path):
    r, _ = run("plan-motion", "--scene", DEMO_SCENE, "--start-q", '{"right_s0": ' + HUGE + "}", "--goal-q", "{}")
    assert_input_error(r, "--start-q", "too large")
    r, _ = run("plan-motion", "--scene", DEMO_SCENE, "--start-q", "[" * 60_000 + "]" * 60_000, "--goal-q", "{}")
    assert_input_error(r, "--start-q", "nested")


@pytest.mark.parametrize("command", ["check", "object", "params", "scene", "queries"])
def test_a_fifo_without_a_writer_is_refused_without_blocking(tmp_path, command, small_params):
    fifo = tmp_path / "input.fifo"
    os.mkfifo(fifo)
    args = {"check": ["check", fifo],
            "object": ["build-db", "--object", fifo, "--out", tmp_path / "x.h5"],
            "params": ["build-db", "--object", OBJECTS / "bar.stl", "--params", fifo, "--out", tmp_path / "x.h5"],
            "scene": ["plan-motion", "--scene", fifo, "--start-q", "{}", "--goal-q", "{}"],
            "queries": ["plan-pickplace", "--object-db", ROOT / "databases" / "l_bracket.h5", "--scene", DEMO_SCENE,
                        "--queries", fifo]}[command]
    r, seconds = run(*args, timeout=60)
    assert_input_error(r, "input.fifo", "not a regular file")
    assert seconds < 30
    assert not (tmp_path / "x.h5").exists()


def test_dev_zero_a_directory_and_a_symlink_loop(tmp_path):
    r, seconds = run("check", "/dev/zero", timeout=60)
    assert_input_error(r, "/dev/zero", "not a regular file")
    assert seconds < 30
    r, _ = run("build-db", "--object", tmp_path, "--out", tmp_path / "x.h5")
    assert_input_error(r, str(tmp_path), "directory")
    loop = tmp_path / "loop.stl"
    os.symlink(loop, loop)
    r, _ = run("build-db", "--object", loop, "--out", tmp_path / "x.h5")
    assert_input_error(r, "loop.stl", "symbolic links")
    scene = tmp_path / "scene.toml"
    scene.write_text(f'robot = "baxter"\n[[fixture]]\nname = "t"\nmesh = "{loop}"\npose = "0,0,0,0,0,0,1"\n')
    r, _ = run("plan-motion", "--scene", scene, "--start-q", "{}", "--goal-q", "{}")
    assert_input_error(r, "loop.stl", "symbolic links")


def test_a_path_whose_bytes_are_not_utf8(tmp_path):
    bad = os.fsencode(tmp_path) + b"/part\xff.stl"
    with open(bad, "wb") as fh:
        fh.write((OBJECTS / "bar.stl").read_bytes())
    r, _ = run("build-db", "--object", bad, "--out", tmp_path / "x.h5")
    assert_input_error(r, "--object", "not UTF-8", "part\\xff.stl")


@pytest.mark.parametrize("out", ["/proc/self/x.h5", "/sys/kernel/x.h5"])
def test_out_under_proc_or_sys_is_refused(tmp_path, out):
    r, _ = run("build-db", "--object", OBJECTS / "bar.stl", "--out", out)
    assert_input_error(r, "--out", out, "/proc or /sys")

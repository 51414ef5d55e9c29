"""Many queries and many parts: batch throughput, start-up, catalogue builds on Dask.

1. Throughput: N queries of the demo cell (the L-bracket; starts on the table, goals from
   plan-place in the tray and on the table, as bench/pickplace.py draws them) in one
   ``plan-pickplace --queries`` batch against N separate ``plan-pickplace`` commands. Every
   batch answer is compared with its separate command's (all but ``timing_s``): they must be equal.
2. Start-up: ``dualarm inspect``, ``plan-place`` and ``plan-pickplace`` as whole commands (a
   subprocess: wall and CPU time, children included) against the planning alone (in-process,
   everything loaded), and the import time of each library a command may load.
3. Catalogue: the eight shipped parts built one ``build-db --object`` after another against one
   ``build-db --catalogue`` on a LocalCluster of 2 workers; the databases must be byte-identical.

Run: ``nice .venv/bin/python bench/scale.py [--queries N] [--params PARAMS.toml] [--skip-catalogue]``
(builds databases/l_bracket.h5 and databases/tray_env.h5 first if missing). The machine's load
average is printed: on 2 shared cores wall times vary with it, CPU times much less.
"""

from __future__ import annotations

import argparse
import json
import os
import resource
import subprocess
import sys
import tempfile
import time
from pathlib import Path

import numpy as np

ROOT = Path(__file__).resolve().parents[1]
sys.path.insert(0, str(ROOT))
sys.path.insert(0, str(ROOT / "bench"))

from pickplace import OBJECT_DB, SCENE, TRAY_DB, pairs  # noqa: E402

from dualarm_cli.poses import pose_to_json  # noqa: E402

DUALARM = [sys.executable, "-m", "dualarm_cli"]
PARTS = ("bar", "hex_prism", "l_bracket", "notched_block", "peg", "square_bar", "t_part", "wide_block")


def run(args, **kw) -> tuple[subprocess.CompletedProcess, float, float]:
    """A dualarm subprocess: (result, wall s, CPU s of the children it started, themselves included)."""
    before = resource.getrusage(resource.RUSAGE_CHILDREN)
    started = time.perf_counter()
    r = subprocess.run([*DUALARM, *map(str, args)], cwd=ROOT, capture_output=True, text=True, **kw)
    wall = time.perf_counter() - started
    after = resource.getrusage(resource.RUSAGE_CHILDREN)
    return r, wall, (after.ru_utime - before.ru_utime) + (after.ru_stime - before.ru_stime)


def load() -> str:
    return "load average " + ", ".join(f"{v:.1f}" for v in os.getloadavg())


def throughput(n: int, n_separate: int, motions: int) -> None:
    rng = np.random.default_rng(0)
    queries = []
    while len(queries) < n:
        queries += pairs(rng)
    queries = queries[:n]
    lines = [json.dumps({"id": k, "start": pose_to_json(T_start), "goal": pose_to_json(T_goal)})
             for k, (_, T_start, T_goal) in enumerate(queries)]
    common = ["plan-pickplace", "--object-db", OBJECT_DB, "--scene", SCENE]
    print(f"throughput, demo cell, {n} queries, {load()}", flush=True)
    with tempfile.TemporaryDirectory() as tmp:
        file = Path(tmp) / "queries.jsonl"
        file.write_text("\n".join(lines) + "\n")
        for workers in (1, 2):
            r, wall, cpu = run([*common, "--queries", file, "--postures-only", "--workers", workers])
            answers = [json.loads(line) for line in r.stdout.splitlines()]
            assert [a["id"] for a in answers] == list(range(n)), r.stderr
            solved = sum(a["status"] == "ok" for a in answers)
            print(f"  one --queries batch, postures only, --workers {workers}: {wall:.1f} s wall, {cpu:.1f} s CPU "
                  f"-> {n / wall:.1f} queries/s, {cpu / n:.3f} CPU s a query ({solved}/{n} with a plan, "
                  f"exit {r.returncode}; {load()})", flush=True)
        if motions:
            file.write_text("\n".join(lines[:motions]) + "\n")
            for workers in (1, 2):
                r, wall, cpu = run([*common, "--queries", file, "--workers", workers])
                got = [json.loads(line) for line in r.stdout.splitlines()]
                moving = sum("motion" in a for a in got)
                print(f"  the first {motions} with motions, --workers {workers}: {wall:.1f} s wall, {cpu:.1f} s CPU "
                      f"-> {motions / wall:.2f} queries/s ({moving}/{motions} with a motion; {load()})", flush=True)
    separate, separate_cpu, differ = 0.0, 0.0, 0
    for k, (_, T_start, T_goal) in enumerate(queries[:n_separate]):
        one, wall_one, cpu_one = run([*common, "--start", json.dumps(pose_to_json(T_start)),
                                      "--goal", json.dumps(pose_to_json(T_goal)), "--postures-only"])
        separate += wall_one
        separate_cpu += cpu_one
        expected = json.loads(one.stdout)
        got = dict(answers[k])
        got.pop("id")
        for plan in (expected, got):
            plan.pop("timing_s", None)
        differ += json.dumps(expected) != json.dumps(got)
    m = n_separate
    if m:
        print(f"  the first {m} as separate commands: {separate:.1f} s wall, {separate_cpu:.1f} s CPU -> "
              f"{m / separate:.2f} queries/s; the batch (--workers 2) {(separate / m) / (wall / n):.1f}x faster per "
              f"query; answers differing from the batch's: {differ}")


def median_of(args, repeat: int) -> tuple[float, float, subprocess.CompletedProcess]:
    runs = [run(args) for _ in range(repeat)]
    return (float(np.median([w for _, w, _ in runs])), float(np.median([c for _, _, c in runs])), runs[-1][0])


def kept_open(n: int = 10) -> None:
    """One query at a time into one kept-open ``plan-pickplace --queries -`` process (a program driving it through a
    pipe): the latency of each answer after the first, against the one-query command's whole time."""
    lines = [json.dumps({"id": k, "start": pose_to_json(T_start), "goal": pose_to_json(T_goal)})
             for k, (_, T_start, T_goal) in enumerate(pairs(np.random.default_rng(0))[:n])]
    cmd = [*DUALARM, "plan-pickplace", "--object-db", str(OBJECT_DB), "--scene", str(SCENE), "--queries", "-",
           "--postures-only", "--workers", "1"]
    started = time.perf_counter()
    p = subprocess.Popen(cmd, cwd=ROOT, stdin=subprocess.PIPE, stdout=subprocess.PIPE, text=True, bufsize=1)
    latency = []
    for k, line in enumerate(lines):
        t = time.perf_counter()
        p.stdin.write(line + "\n")
        p.stdin.flush()
        assert json.loads(p.stdout.readline())["id"] == k
        latency.append(time.perf_counter() - (started if k == 0 else t))
    p.stdin.close()
    p.wait()
    print(f"  one query at a time into a kept-open plan-pickplace --queries - (--workers 1): first answer "
          f"{latency[0]:.2f} s after the start, then {np.median(latency[1:]):.3f} s median, {max(latency[1:]):.3f} s "
          f"worst an answer ({n - 1} queries, {load()})")


def startup(repeat: int = 5) -> None:
    from dualarm_cli.db.hdf5 import read_database
    from dualarm_cli.db.summary import summarise
    from dualarm_cli.placement.planner import plan_place
    from dualarm_cli.planning.pickplace import PickPlaceSession
    from dualarm_cli.poses import parse_pose

    tray_pose = "0.65,0.65,-0.18,0,0,0,1"
    start, goal = "0.7,-0.7,-0.1499,0,0,0,1", "0.66,0.65,-0.1399,0,0,0,1"
    print(f"start-up, median of {repeat} runs, {load()}")
    wall, cpu, _ = median_of(["inspect", OBJECT_DB], repeat)
    started = time.perf_counter()
    summarise(read_database(OBJECT_DB, kind=None)).text()
    alone = time.perf_counter() - started
    print(f"  inspect ({OBJECT_DB.stat().st_size / 1e6:.1f} MB database): whole {wall:.2f} s wall, {cpu:.2f} s CPU; "
          f"reading and summarising alone {alone * 1000:.0f} ms")
    wall, cpu, _ = median_of(["plan-place", "--object-db", OBJECT_DB, "--env-db", TRAY_DB, "--env-pose", tray_pose,
                              "--point", "0,0,0.01", "--top", "1"], repeat)
    obj, env = read_database(OBJECT_DB, "object"), read_database(TRAY_DB, "environment")
    T_tray = parse_pose(tray_pose)
    plan_place(obj, env, T_tray, np.array([0.0, 0.0, 0.01]), top=1)         # warm (the first LP imports scipy)
    started = time.perf_counter()
    plan_place(obj, env, T_tray, np.array([0.0, 0.0, 0.01]), top=1)
    alone = time.perf_counter() - started
    print(f"  plan-place: whole {wall:.2f} s wall, {cpu:.2f} s CPU; planning alone {alone * 1000:.0f} ms")
    args = ["plan-pickplace", "--object-db", OBJECT_DB, "--scene", SCENE, "--start", start, "--goal", goal,
            "--postures-only"]
    for workers in (1, 2):
        wall, cpu, last = median_of([*args, "--workers", workers], repeat)
        timing = json.loads(last.stdout)["timing_s"]
        print(f"  plan-pickplace --postures-only --workers {workers}: whole {wall:.2f} s wall, {cpu:.2f} s CPU; in it set-up "
              f"{timing['setup']:.2f} s, planning {timing['planning']:.3f} s")
    with PickPlaceSession(OBJECT_DB, SCENE) as session:
        session.plan(parse_pose(start), parse_pose(goal), postures_only=True)
        started = time.perf_counter()
        session.plan(parse_pose(start), parse_pose(goal), postures_only=True)
        alone = time.perf_counter() - started
    print(f"  plan-pickplace planning alone (warm session, 2 workers) {alone * 1000:.0f} ms")
    kept_open()
    print("  where a plan-pickplace --postures-only command's CPU goes (a fresh interpreter, libraries imported in the "
          "order the command needs them, s of CPU):")
    r = subprocess.run([sys.executable, "-c", FLOOR, str(OBJECT_DB), str(SCENE), start, goal], capture_output=True,
                       text=True, cwd=ROOT)
    print(r.stdout.rstrip() or r.stderr.strip()[-300:])
    probe = "import time, numpy; t = time.process_time(); import {m}; print(round(time.process_time() - t, 3))"
    r = subprocess.run([sys.executable, "-c", probe.format(m="dask.distributed")], capture_output=True, text=True)
    print(f"    (not imported by it: dask.distributed {r.stdout.strip() or r.stderr.strip()[-80:]}; toppra, ompl and "
          "matplotlib only when motions are planned)")


# The stages of one plan-pickplace --postures-only command in one interpreter, CPU time of each.
FLOOR = """
import sys, time
clock = time.process_time
stages, mark = [], clock()
def stage(name):
    global mark
    now = clock(); stages.append((name, now - mark)); mark = now
stages.append(("interpreter start-up", mark))
import numpy; stage("numpy")
import click; stage("click")
import h5py; stage("h5py")
import pinocchio, coal; stage("pinocchio + coal")
import scipy.spatial; stage("scipy.spatial (support polygons' hulls, rotations)")
import trimesh; stage("trimesh (fixture meshes, contact faces; networkx with it when installed)")
from dualarm_cli.robot import ik; stage("the IK kernel (" + ("compiled ahead of time" if "numba" not in sys.modules
                                                              else "numba JIT from its cache") + ")")
from dualarm_cli.planning.pickplace import PickPlaceSession; from dualarm_cli.poses import parse_pose
stage("dualarm_cli's own modules")
session = PickPlaceSession(sys.argv[1], sys.argv[2], workers=1); stage("set-up (scene, robot, database, IK)")
plan = session.plan(parse_pose(sys.argv[3]), parse_pose(sys.argv[4]), postures_only=True); stage("planning")
import json; json.dumps(plan.to_json()); stage("the plan's JSON")
stages.append(("(scipy.optimize imported: an LP was needed)" if "scipy.optimize" in sys.modules else
               "(scipy.optimize not imported: every rest judged without an LP)", 0.0))
for name, cpu in stages:
    print(f"    {name:70s} {cpu:.3f}")
print(f"    {'whole':70s} {clock():.3f}")
"""


def catalogue(params: Path | None) -> None:
    extra = [] if params is None else ["--params", params]
    print(f"catalogue: the {len(PARTS)} shipped parts, Baxter, "
          f"{'default parameters' if params is None else params}, {load()}")
    with tempfile.TemporaryDirectory() as tmp:
        tmp = Path(tmp)
        for workers in (1, 0):
            total, cpu = 0.0, 0.0
            for part in PARTS:
                r, wall, c = run(["build-db", "--object", f"objects/{part}.stl", "--out", tmp / f"{part}.h5",
                                  "--workers", workers, *extra])
                assert r.returncode == 0, r.stderr
                total, cpu = total + wall, cpu + c
            label = "1 IK process each" if workers == 1 else "its default IK pool (one per core) each"
            print(f"  one after another, {label}: {total:.1f} s wall, {cpu:.1f} s CPU")
            if workers == 1:
                sequential = total
        listing = tmp / "parts.txt"
        listing.write_text("".join(f"{ROOT / 'objects' / part}.stl\n" for part in PARTS))
        r, wall, _ = run(["build-db", "--catalogue", listing, "--out", tmp / "cat", "--workers", 2, *extra])
        assert r.returncode == 0, r.stderr
        same = sum((tmp / "cat" / f"{p}.h5").read_bytes() == (tmp / f"{p}.h5").read_bytes() for p in PARTS)
        # (no CPU figure: the local workers are forked by Dask's fork server, not children of the command)
        print(f"  --catalogue on a LocalCluster of 2 workers: {wall:.1f} s wall "
              f"({sequential / wall:.2f}x the one-IK-process sequence); byte-identical {same}/{len(PARTS)}; {load()}")
        r, wall, _ = run(["build-db", "--catalogue", listing, "--out", tmp / "cat", "--workers", 2, *extra])
        kept = sum(json.loads(line)["status"] == "kept" for line in r.stdout.splitlines())
        print(f"  again, nothing changed: {wall:.1f} s, {kept}/{len(PARTS)} kept")


def main() -> None:
    parser = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    parser.add_argument("--queries", type=int, default=100, help="queries of the throughput test")
    parser.add_argument("--separate", type=int, default=20,
                        help="how many of the queries also run as separate commands, compared with the batch's")
    parser.add_argument("--motions", type=int, default=2,
                        help="how many of the queries also run as a batch with motions, with 1 and 2 workers (0: none; "
                             "minutes each: the demo query's motions took 154 s at idle on main at 1efd7ff)")
    parser.add_argument("--params", type=Path, default=None, help="build parameters of the catalogue test")
    parser.add_argument("--skip-catalogue", action="store_true", help="leave out the catalogue builds (minutes)")
    parser.add_argument("--only", choices=("throughput", "startup", "catalogue"), default=None)
    args = parser.parse_args()
    for db, build in ((OBJECT_DB, ["--object", "objects/l_bracket.stl"]),
                      (TRAY_DB, ["--environment", "objects/fixtures/tray.stl"])):
        if not db.exists():
            subprocess.run([*DUALARM, "build-db", *build, "--out", str(db)], cwd=ROOT, check=True)
    if args.only in (None, "startup"):
        startup()
    if args.only in (None, "throughput"):
        throughput(args.queries, min(args.separate, args.queries), args.motions)
    if args.only == "catalogue" or (args.only is None and not args.skip_catalogue):
        catalogue(args.params)


if __name__ == "__main__":
    main()

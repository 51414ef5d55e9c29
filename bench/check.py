"""Time `dualarm check` on plans with a motion: the whole command, and the sweep per configuration.

The plans: tests/check_motion_plan.py's hand-built one (pick and place of a box by the right
hand: eight segments, about 410 swept configurations); `make demo`'s query and issue 21's
one-arm query (``--start 0.55,-0.3,-0.1499,0,0,0,1 --goal 0.5,-0.12,-0.1499,0,0,0,1 --strategy
right``), planned here with `dualarm plan-pickplace` on databases/l_bracket.h5 when it exists
(``databases/demo_plan.json`` is used for the first when `make demo` wrote it). Each is checked
as planned (no ``margins``: every clearance class judged at contact) and with the clearance
table's default margins written into it; the smallest clearance per class is printed with where
it occurs. The whole command is a fresh process (Python start and imports included), median of
RUNS; CPU time is the child's user + system time.

Then the checker's resting contact on bench/placement.py's large curved case: the noisy
ellipsoid (5,120 faces) sunk 0.1 mm into the dome (20,480 faces), `resting_contact` (the gap
and the touching set: object triangles clipped against fixture triangles), median of RUNS.

    .venv/bin/python bench/check.py [--rest-only]
"""

from __future__ import annotations

import json
import os
import resource
import statistics
import subprocess
import sys
import tempfile
import time
from pathlib import Path

import numpy as np

ROOT = Path(__file__).resolve().parents[1]
sys.path.insert(0, str(ROOT))
sys.path.insert(0, str(ROOT / "tests"))

sys.path.insert(0, str(ROOT / "bench"))

from check_motion_plan import MotionPlan, description_with_accelerations  # noqa: E402
from dualarm_cli.check import check_plan  # noqa: E402
from dualarm_cli.check.contact import fixture_gap, resting_contact  # noqa: E402
from dualarm_cli.check.world import Body, World  # noqa: E402
from placement import curved_large  # noqa: E402

RUNS = 3
MARGINS = {"robot_fixture": 0.010, "hand_fixture_near": 0.003, "arm_arm": 0.010, "hand_hand": 0.003, "self": 0.0,
           "robot_object": 0.010, "fingers_object": 0.003, "object_fixture": 0.010}   # BRIEF.md's defaults
PLACE = ["plan-place", "--object-db", "databases/l_bracket.h5", "--env-db", "databases/tray_env.h5", "--env-pose",
         "0.65,0.65,-0.18,0,0,0,1", "--point", "0,0,0.01", "--top", "1"]          # make demo's goal in the tray
QUERIES = {"demo (make demo's query)": ["--start", "0.7,-0.7,-0.1499,0,0,0,1", "--goal", "-"],
           "issue 21's one-arm query": ["--start", "0.55,-0.3,-0.1499,0,0,0,1", "--goal", "0.5,-0.12,-0.1499,0,0,0,1",
                                        "--strategy", "right"]}


def command(plan: Path) -> tuple[float, float, str]:
    """Median wall-clock and CPU seconds of `dualarm check PLAN`, and its status."""
    walls, cpus, status = [], [], ""
    for _ in range(RUNS):
        before = resource.getrusage(resource.RUSAGE_CHILDREN)
        started = time.perf_counter()
        r = subprocess.run([sys.executable, "-m", "dualarm_cli", "check", str(plan)], capture_output=True, text=True,
                           cwd=ROOT)
        walls.append(time.perf_counter() - started)
        after = resource.getrusage(resource.RUSAGE_CHILDREN)
        cpus.append(after.ru_utime - before.ru_utime + after.ru_stime - before.ru_stime)
        status = json.loads(r.stdout)["status"] if r.stdout else r.stderr.strip()
    return statistics.median(walls), statistics.median(cpus), status


def main() -> None:
    print(f"load average {os.getloadavg()[0]:.1f}")
    with tempfile.TemporaryDirectory() as folder:
        folder = Path(folder)
        if "--rest-only" in sys.argv[1:]:
            curved_rest(folder)
            return
        made = MotionPlan(folder, description_with_accelerations(folder))
        plans = [("hand-built box plan (8 segments)", made.json)] + planned(folder)
        for name, plan in plans:
            for margins in (None, MARGINS):
                if margins is not None:
                    plan = {**plan, "margins": margins}
                path = folder / "plan.json"
                path.write_text(json.dumps(plan))
                started = time.process_time()
                report = check_plan(plan)
                cpu = time.process_time() - started
                swept = "; ".join(n for n in report.notes if "swept at" in n or "bounded between" in n)
                wall, child_cpu, status = command(path)
                print(f"{name}, {'margins ' if margins else 'no margins'}: {status}; {swept}; check_plan {cpu:.2f} s "
                      f"CPU in this process; `dualarm check` {wall:.2f} s wall, {child_cpu:.2f} s CPU (median of {RUNS})")
                for f in report.failures:
                    print(f"    fails {f.claim} (segment {f.segment}): {f.detail}")
                for c, v in (report.clearance or {}).items():
                    print(f"    {c}: " + ("no pair" if v is None else "farther than 2 cm past its margin everywhere, "
                          f"proved >= {v['lower_bound'] * 1000:.2f} mm" if v["clearance"] is None else
                          f"{v['clearance'] * 1000:.3f} mm, segment {v['segment']} t = {v['t']:.3f} s, "
                          f"{v['shapes'][0]} / {v['shapes'][1]}; margin {v['margin'] * 1000:g} mm, {v['verdict']} "
                          f"(bound {v['lower_bound'] * 1000:.3f} mm)"))
        curved_rest(folder)
    print(f"load average {os.getloadavg()[0]:.1f} at end")


def planned(folder: Path) -> list[tuple[str, dict]]:
    """The demo's and issue 21's one-arm plans, planned now (``databases/demo_plan.json`` for the demo if written)."""
    db = ROOT / "databases" / "l_bracket.h5"
    out = []
    for name, query in QUERIES.items():
        demo = ROOT / "databases" / "demo_plan.json"
        if name.startswith("demo") and demo.is_file():
            out.append(("databases/demo_plan.json", json.loads(demo.read_text())))
            continue
        if not db.is_file():
            print(f"{name}: {db} missing (make demo builds it)")
            continue
        goals = None
        if "-" in query:
            goals = subprocess.run([sys.executable, "-m", "dualarm_cli", *PLACE], capture_output=True, text=True,
                                   cwd=ROOT).stdout
        r = subprocess.run([sys.executable, "-m", "dualarm_cli", "plan-pickplace", "--object-db", str(db), "--scene",
                            str(ROOT / "scenes" / "demo.toml"), *query], capture_output=True, text=True, cwd=ROOT,
                           input=goals)
        if r.returncode:
            print(f"{name}: plan-pickplace exit {r.returncode}: {r.stderr.strip()}")
            continue
        out.append((name, json.loads(r.stdout)))
    return out


def curved_rest(folder: Path) -> None:
    """The checker's touching set of the noisy ellipsoid sunk 0.1 mm into the dome."""
    import trimesh

    part_path, dome_path = curved_large(folder)
    part, dome = trimesh.load(part_path, force="mesh"), trimesh.load(dome_path, force="mesh")
    world = World(None, [Body("dome", dome)], Body("part", part))
    T = np.eye(4)
    T[2, 3] = dome.bounds[1, 2] - part.bounds[0, 2] + 1e-3
    placed = part.copy()
    placed.apply_transform(T)
    world.place_object(T)
    T[2, 3] -= fixture_gap(world, 0, placed) + 1e-4
    walls, cpus = [], []
    for _ in range(RUNS):
        wall, cpu = time.perf_counter(), time.process_time()
        rest = resting_contact(world, T, band=2e-4)
        walls.append(time.perf_counter() - wall)
        cpus.append(time.process_time() - cpu)
    print(f"resting contact, noisy ellipsoid ({len(part.faces):,} faces) on the dome ({len(dome.faces):,} faces): "
          f"gap {rest.gap * 1000:.3f} mm, {len(rest.points)} contact points; {statistics.median(walls):.2f} s wall, "
          f"{statistics.median(cpus):.2f} s CPU (median of {RUNS})")


if __name__ == "__main__":
    main()

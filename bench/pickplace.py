"""plan-pickplace in the demo cell: success rate, planning time, and the whole command's time.

A fixed set of 24 start/goal pairs for the L-bracket (seed 0): 12 from the table's
right-only band (y -0.75..-0.62) into the tray (left arm only), 6 back out of the tray
onto the right-only band, 6 between table spots both arms reach. Goals in the tray are
plan-place's answers near points spread over the tray floor. Every plan is checked with
`dualarm check`'s library function.

Planning time is what ``timing_s.planning`` reports (filters, handover search and
collision checks; databases, robot and IK pool already loaded), measured in one process
over all pairs. The whole command is ``dualarm plan-pickplace`` run as a subprocess
(Python start-up, imports, loading, the IK pool, planning, JSON) with ``--postures-only``
(the motion between the postures is bench/motion.py's), timed for every pair.

Run: ``.venv/bin/python bench/pickplace.py`` (builds databases/l_bracket.h5 and
databases/tray_env.h5 first if they are missing or stale, as `make demo` does: :func:`stale`).
"""

from __future__ import annotations

import json
import subprocess
import sys
import time
from pathlib import Path

import h5py
import numpy as np

ROOT = Path(__file__).resolve().parents[1]
sys.path.insert(0, str(ROOT))

from dualarm_cli.check import check_plan  # noqa: E402
from dualarm_cli.db.hdf5 import read_database  # noqa: E402
from dualarm_cli.db.schema import SCHEMA_VERSION  # noqa: E402
from dualarm_cli.errors import NoSolution  # noqa: E402
from dualarm_cli.placement.planner import plan_place  # noqa: E402
from dualarm_cli.planning.pickplace import PickPlaceSession  # noqa: E402
from dualarm_cli.poses import pose_to_json  # noqa: E402

PART = "l_bracket"
HALF_HEIGHT = 0.03
TABLE_TOP = -0.18
GAP = 1e-4
SCENE = ROOT / "scenes" / "demo.toml"
OBJECT_DB = ROOT / "databases" / f"{PART}.h5"
TRAY_DB = ROOT / "databases" / "tray_env.h5"
SCHEMA_FILE = ROOT / "dualarm_cli" / "db" / "schema.py"
T_WORLD_TRAY = np.array([[1, 0, 0, 0.65], [0, 1, 0, 0.65], [0, 0, 1, TABLE_TOP], [0, 0, 0, 1.0]])


def on_table(x: float, y: float, yaw: float) -> np.ndarray:
    c, s = np.cos(yaw), np.sin(yaw)
    return np.array([[c, -s, 0, x], [s, c, 0, y], [0, 0, 1, TABLE_TOP + HALF_HEIGHT + GAP], [0, 0, 0, 1.0]])


def pairs(rng: np.random.Generator) -> list[tuple[str, np.ndarray, np.ndarray]]:
    obj, tray = read_database(OBJECT_DB, "object"), read_database(TRAY_DB, "environment")

    def in_tray() -> np.ndarray:
        point = np.array([rng.uniform(-0.05, 0.05), rng.uniform(-0.03, 0.03), 0.01])
        return plan_place(obj, tray, T_WORLD_TRAY, point, top=1, seed=int(rng.integers(1 << 30))
                          ).placements[0].T_world_object

    def right_only() -> np.ndarray:
        return on_table(rng.uniform(0.60, 0.85), rng.uniform(-0.75, -0.62), rng.uniform(-np.pi, np.pi))

    def shared() -> np.ndarray:
        return on_table(rng.uniform(0.47, 0.52), rng.uniform(-0.45, -0.12), rng.uniform(-np.pi, np.pi))

    out = [("right-only -> tray", right_only(), in_tray()) for _ in range(12)]
    out += [("tray -> right-only", in_tray(), right_only()) for _ in range(6)]
    out += [("shared -> shared", shared(), shared()) for _ in range(6)]
    return out


def demo_query() -> tuple[str, np.ndarray, np.ndarray]:
    """make demo's query: the part at (0.7, -0.7) into the tray at plan-place's first placement."""
    obj, tray = read_database(OBJECT_DB, "object"), read_database(TRAY_DB, "environment")
    goal = plan_place(obj, tray, T_WORLD_TRAY, np.array([0.0, 0.0, 0.01]), top=1).placements[0].T_world_object
    start = np.eye(4)
    start[:3, 3] = [0.7, -0.7, -0.1499]
    return "make demo", start, goal


def solve_and_check(session: PickPlaceSession, T_start, T_goal, strategy="auto", mass=None):
    """One query on a loaded session, postures only: (seconds, plan or None, no-plan reason, check report or None)."""
    started = time.perf_counter()
    try:
        plan = session.plan(T_start, T_goal, strategy, mass=mass, postures_only=True)
    except NoSolution as exc:
        return time.perf_counter() - started, None, exc.reason, None
    seconds = time.perf_counter() - started
    return seconds, plan, "", check_plan(plan.to_json())


def stale(db: Path, deps: list[Path]) -> str:
    """Why ``db`` must be (re)built, '' if it need not: missing, unreadable, written at another schema version, or
    older than one of ``deps`` (the Makefile's rule: its mesh, the robot description, dualarm_cli/db/schema.py)."""
    if not db.exists():
        return "missing"
    try:
        with h5py.File(db, "r") as f:
            version = int(f.attrs["schema_version"])
    except (OSError, KeyError, TypeError, ValueError) as exc:
        return f"unreadable ({exc})"
    if version != SCHEMA_VERSION:
        return f"schema {version}, not {SCHEMA_VERSION}"
    newer = [d.name for d in deps if d.stat().st_mtime > db.stat().st_mtime]
    return f"older than {', '.join(newer)}" if newer else ""


def ensure_database(db: Path, args: list[str], robot: bool) -> None:
    """Build ``db`` by `dualarm build-db ARGS --out DB` (ARGS: ``--object MESH`` or ``--environment MESH``, then any
    flags) when :func:`stale` says so; an object database also depends on the robot description."""
    deps = [ROOT / args[1], SCHEMA_FILE] + ([ROOT / "robots" / "baxter.toml"] if robot else [])
    why = stale(db, deps)
    if why:
        print(f"building {db.relative_to(ROOT)} ({why})", file=sys.stderr, flush=True)
        subprocess.run([sys.executable, "-m", "dualarm_cli", "build-db", *args, "--out", str(db)], cwd=ROOT,
                       check=True, stdout=subprocess.DEVNULL)


def ensure_databases() -> None:
    """Build databases/l_bracket.h5 and databases/tray_env.h5 if they are missing or stale (as `make demo` does)."""
    ensure_database(OBJECT_DB, ["--object", f"objects/{PART}.stl"], robot=True)
    ensure_database(TRAY_DB, ["--environment", "objects/fixtures/tray.stl"], robot=False)


def main() -> None:
    ensure_databases()
    queries = pairs(np.random.default_rng(0))
    planning, strategies, failures, invalid = [], {}, [], 0
    with PickPlaceSession(OBJECT_DB, SCENE) as session:             # what plan-pickplace loads, loaded once
        session.plan(queries[0][1], queries[0][2], postures_only=True)  # warm-up
        for label, T_start, T_goal in queries:
            seconds, plan, reason, report = solve_and_check(session, T_start, T_goal)
            planning.append(seconds)
            if plan is None:
                failures.append(f"{label}: no plan: {reason[:160]}")
                continue
            strategies[plan.strategy] = strategies.get(plan.strategy, 0) + 1
            if not report.ok:
                invalid += 1
                failures.append(f"{label}: {plan.strategy} plan fails `dualarm check`: "
                                + "; ".join(f"{f.step_name} {f.claim} ({f.detail[:80]})" for f in report.failures))
    whole = []
    for label, T_start, T_goal in queries:
        started = time.perf_counter()
        subprocess.run([sys.executable, "-m", "dualarm_cli", "plan-pickplace", "--object-db", str(OBJECT_DB),
                        "--scene", str(SCENE), "--start", json.dumps(pose_to_json(T_start)),
                        "--goal", json.dumps(pose_to_json(T_goal)), "--postures-only"], cwd=ROOT, capture_output=True)
        whole.append(time.perf_counter() - started)
    n = len(queries)
    solved = n - sum(': no plan: ' in line for line in failures)
    print(f"plan-pickplace, demo cell, {PART}: {n} start/goal pairs (seed 0), 2 IK workers")
    print(f"  solved {solved}/{n} ({100 * solved / n:.0f} %), strategies {strategies}, "
          f"plans failing `dualarm check`: {invalid}")
    print(f"  planning time   median {np.median(planning) * 1000:.0f} ms, worst {max(planning) * 1000:.0f} ms")
    print(f"  whole command   median {np.median(whole):.2f} s, worst {max(whole):.2f} s (subprocess, start-up included)")
    for line in failures:
        print(f"  {line}")


if __name__ == "__main__":
    main()

"""The manipulation graph: time to the first plan with 0, 1, 2 and 3 grasp changes, and how lazy the search is.

Two cells, each in one warm process (databases, robot, IK pool loaded; posture level, no
motions unless said), every plan run through `dualarm check`'s ``check_plan``:

- the demo cell: the 24 L-bracket queries of bench/pickplace.py (seed 0) under ``auto``
  (plans with 0 or 1 grasp change here, whatever is cheapest) and, on the first 8 queries,
  under forced sequences of 2 and 3 changes (``place-regrasp+handover``,
  ``handover+place-regrasp``, ``place-regrasp+place-regrasp+handover``); the 6 pairs both
  arms reach with the part weighing 3 kg (over one arm's payload: two-handed holds only)
  under ``auto`` and forced ``both-place-regrasp``; then ``--motions N``
  queries under ``auto`` with the motion layer (lazily along whole paths, docs/graph.md);
- the split cell (scenes/split.toml: a bench under each arm, nothing where both reach) with
  the coarse L-bracket (60 grasps a hand, 12 handover poses; databases/l_bracket_coarse.h5,
  built if missing or stale): 48 queries from a random rest on the right bench to a random rest on the
  left one (seed 0) under ``auto``, where a put-down is taken again only by the hand that made
  it, so auto chains two changes (turned over, then handed over, or the reverse) wherever no
  handover joins a start grasp to a goal grasp; then the first ``--motions N`` two-change
  queries with motions.

Reported per run: plans found by number of grasp changes, plans failing the check, median
and worst time to the first plan (s, the call to ``plan_manipulation``: wall, and the
process's CPU time beside it, with the load average, because the machine may be shared),
and the edges the lazy search evaluated (took from its queue and checked) against the
edges of the whole graph of the query (``Tables.edge_count``).

``--forced-motions N`` plans instead the forced sequences (2 and 3 changes) of the demo cell's
first N queries with motions, each under ``--time-limit`` (default 10 s, plan-pickplace's),
once with ``GraphParams.motion_region`` 0 (a failed motion drops its edge only: before issue
23) and once with the default (a failed transfer drops the region of its target, docs/graph.md):
per run the answers (complete, cut by the limit with a plan, no plan), the median and worst query
time, and the motions planned, failed and spared (dropped by a region, never planned).

Run: ``.venv/bin/python bench/graph.py [--motions N] [--cells demo,split] [--only STRATEGY]`` (a few minutes),
``.venv/bin/python bench/graph.py --forced-motions N [--time-limit S]``.
"""

from __future__ import annotations

import argparse
import os
import sys
import tempfile
import time
from pathlib import Path

import numpy as np

sys.path.insert(0, str(Path(__file__).resolve().parent))

import pickplace as triple  # noqa: E402  (the same queries and scene)
from dualarm_cli.db.hdf5 import read_database  # noqa: E402
from dualarm_cli.errors import NoSolution  # noqa: E402
from dualarm_cli.planning.graph import manipulation  # noqa: E402
from dualarm_cli.planning.graph.search import ManipulationGraph  # noqa: E402
from dualarm_cli.params import GraphParams  # noqa: E402
from dualarm_cli.planning.pickplace import PickPlaceSession  # noqa: E402

RUNS = (("auto", None), ("place-regrasp+handover", 8), ("handover+place-regrasp", 8), ("place-regrasp+place-regrasp+handover", 8))
HEAVY = 3.0      # kg: over Baxter's 2.2 kg payload per arm, two-handed holds only (the 6 pairs both arms reach)
HEAVY_RUNS = ("auto", "both-place-regrasp")
SPLIT = triple.ROOT / "scenes" / "split.toml"
COARSE_DB = triple.ROOT / "databases" / "l_bracket_coarse.h5"
COARSE_PARAMS = "[grasp]\nmax_grasps = 60\n[regrasp]\nhandover_grid = [1, 1, 1]\norientation_spins = 1\n"


class Counting(ManipulationGraph):
    """The graph of the library, remembered so the benchmark can read its counters after the search."""

    last = None

    def __init__(self, *args, **kwargs):
        super().__init__(*args, **kwargs)
        Counting.last = self


def changes(strategy: str) -> int:
    return 0 if strategy in ("right", "left", "both") else len(strategy.split("+"))


def ensure_coarse_database() -> None:
    """databases/l_bracket_coarse.h5: the L-bracket with 60 grasps a hand and 12 handover poses (`dualarm build-db`),
    built when missing or stale (bench/pickplace.py's ``stale``)."""
    with tempfile.NamedTemporaryFile("w", suffix=".toml") as params:
        params.write(COARSE_PARAMS)
        params.flush()
        triple.ensure_database(COARSE_DB, ["--object", "objects/l_bracket.stl", "--params", params.name], robot=True)


def split_queries(rng: np.random.Generator) -> list[tuple[str, np.ndarray, np.ndarray]]:
    """48 (label, start, goal): a random stable rest of the coarse L-bracket at a random place and yaw on the right
    bench, to one on the left bench."""
    rests = read_database(COARSE_DB, "object").regrasp.T_plane_object

    def on_bench(y_lo: float, y_hi: float) -> tuple[int, np.ndarray]:
        r, yaw = int(rng.integers(len(rests))), rng.uniform(-np.pi, np.pi)
        c, s = np.cos(yaw), np.sin(yaw)
        T = np.array([[c, -s, 0, rng.uniform(0.55, 0.85)], [s, c, 0, rng.uniform(y_lo, y_hi)],
                      [0, 0, 1, triple.TABLE_TOP + triple.GAP], [0, 0, 0, 1.0]])
        return r, T @ rests[r]

    out = []
    for _ in range(48):
        (r, start), (s, goal) = on_bench(-0.78, -0.68), on_bench(0.68, 0.78)
        out.append((f"rest {r} right bench -> rest {s} left bench", start, goal))
    return out


def run(session: PickPlaceSession, queries, strategy: str, mass: float | None = None
        ) -> list[tuple[str, np.ndarray, np.ndarray, int]]:
    """Plan ``queries`` under ``strategy`` (the part weighing ``mass`` kg, default the database's) at the posture level
    and print the summary; the solved queries with their number of grasp changes."""
    by_changes: dict[int, list[tuple[float, float]]] = {}
    invalid, failed, ratios, solved = 0, [], [], []
    for label, T_start, T_goal in queries:
        cpu = time.process_time()
        seconds, result, reason, report = triple.solve_and_check(session, T_start, T_goal, strategy, mass)
        cpu = time.process_time() - cpu        # includes the check; the IK workers' CPU not counted
        graph = Counting.last
        ratios.append((graph.evaluated, graph.tables.edge_count()))
        if result is None:
            failed.append(f"{label} ({seconds:.1f} s): {reason[-160:]}")
            continue
        n = changes(result.strategy)
        by_changes.setdefault(n, []).append((seconds, cpu))
        solved.append((label, T_start, T_goal, n))
        invalid += not report.ok
    weight = "" if mass is None else f" ({mass:g} kg)"
    print(f"  {strategy}{weight}: solved {len(solved)}/{len(queries)}, failing check {invalid}, "
          f"load average {os.getloadavg()[0]:.1f}")
    for n, times in sorted(by_changes.items()):
        wall, cpu = np.array(times).T
        print(f"    {n} grasp change(s): {len(times):2d} plans, time to the first plan median "
              f"{np.median(wall):.3f} s (CPU {np.median(cpu):.3f} s), worst {wall.max():.3f} s")
    if ratios:
        ev, total = np.array(ratios).T
        print(f"    edges evaluated: median {np.median(ev):.0f}, worst {ev.max():.0f}, of {np.median(total):.0f} "
              f"in the whole graph (median share {100 * np.median(ev / total):.3f} %)")
    for line in failed[:3]:
        print(f"    no plan: {line}")
    return solved


def with_motions(session: PickPlaceSession, queries) -> None:
    """Plan ``queries`` under ``auto`` with motions and print each and the median time to the first plan."""
    times = []
    for label, T_start, T_goal in queries:
        started, cpu = time.perf_counter(), time.process_time()
        try:
            plan = session.plan(T_start, T_goal, time_limit=10.0)     # plan-pickplace's default limit
            outcome = f"{plan.strategy}, {plan.motion.duration:.2f} s of motion{'' if plan.complete else ' (cut)'}"
        except NoSolution as exc:
            outcome = f"no plan: {exc.reason[-120:]}"
        times.append(time.perf_counter() - started)
        print(f"  with motions, {label}: {outcome}; first plan after {times[-1]:.1f} s "
              f"(CPU {time.process_time() - cpu:.1f} s), {Counting.last.evaluated} edges evaluated, "
              f"{len(Counting.last.motions.edges)} edge motions planned, load average {os.getloadavg()[0]:.1f}")
    if times:
        print(f"  with motions: median {np.median(times):.1f} s to the first plan")


def forced_with_motions(count: int, time_limit: float) -> None:
    """The forced sequences of the demo cell's first ``count`` queries with motions under ``time_limit``, with and
    without what the search learns from failed motions (``GraphParams.motion_region``)."""
    triple.ensure_databases()
    queries = triple.pairs(np.random.default_rng(0))[:count]
    print(f"forced sequences with motions, demo cell: the first {count} pairs, time limit {time_limit:g} s, "
          f"load average {os.getloadavg()[0]:.1f}")
    for region in (0.0, GraphParams().motion_region):
        params = GraphParams(motion_region=region)
        with PickPlaceSession(triple.OBJECT_DB, triple.SCENE, graph_params=params) as session:
            session.plan(queries[0][1], queries[0][2], postures_only=True)      # warm-up
            for strategy, _ in RUNS[1:]:
                outcomes, times, counts = {"complete": 0, "cut": 0, "no plan": 0}, [], []
                for label, T_start, T_goal in queries:
                    started = time.perf_counter()
                    try:
                        plan = session.plan(T_start, T_goal, strategy, time_limit=time_limit)
                        outcomes["complete" if plan.complete else "cut"] += 1
                    except NoSolution:
                        outcomes["no plan"] += 1
                    times.append(time.perf_counter() - started)
                    motions = Counting.last.motions
                    counts.append((motions.clock.motions, motions.failed, motions.spared))
                planned, failed, spared = np.array(counts).T
                print(f"  motion_region {region:g}, {strategy}: {outcomes}; time median {np.median(times):.1f} s, "
                      f"worst {max(times):.1f} s; motions planned median {np.median(planned):.0f} (worst "
                      f"{planned.max()}), failed median {np.median(failed):.0f}, spared median "
                      f"{np.median(spared):.0f}; "
                      f"load average {os.getloadavg()[0]:.1f}", flush=True)


def main() -> None:
    parser = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    parser.add_argument("--motions", type=int, default=3, help="queries planned with motions under auto (0: none)")
    parser.add_argument("--only", default=None, help="run only this strategy of the demo cell's posture-level runs")
    parser.add_argument("--cells", default="demo,split", help="the cells to run, of demo and split")
    parser.add_argument("--forced-motions", type=int, default=0,
                        help="instead: the forced sequences of the first N demo queries with motions")
    parser.add_argument("--time-limit", type=float, default=10.0, help="each --forced-motions query's (s)")
    args = parser.parse_args()
    cells = args.cells.split(",")
    manipulation.ManipulationGraph = Counting
    if args.forced_motions:
        forced_with_motions(args.forced_motions, args.time_limit)
        return
    if "demo" in cells:
        triple.ensure_databases()
        queries = triple.pairs(np.random.default_rng(0))
        print(f"manipulation graph, demo cell, {triple.PART}: {len(queries)} start/goal pairs of bench/pickplace.py, "
              f"2 IK workers, posture level (no motions); load average {os.getloadavg()[0]:.1f}")
        with PickPlaceSession(triple.OBJECT_DB, triple.SCENE) as session:     # what plan-pickplace loads, loaded once
            session.plan(queries[0][1], queries[0][2], postures_only=True)      # warm-up
            for strategy, first in [r for r in RUNS if args.only in (None, r[0])]:
                run(session, queries[:first], strategy)
            for strategy in [s for s in HEAVY_RUNS if args.only in (None, s)]:
                run(session, queries[18:], strategy, HEAVY)
            with_motions(session, queries[:args.motions])
    if "split" in cells:
        ensure_coarse_database()
        queries = split_queries(np.random.default_rng(0))
        print(f"manipulation graph, split cell, coarse {triple.PART} (60 grasps a hand, 12 handover poses): "
              f"{len(queries)} right bench -> left bench pairs, 2 IK workers; load average {os.getloadavg()[0]:.1f}")
        with PickPlaceSession(COARSE_DB, SPLIT) as session:
            session.plan(queries[0][1], queries[0][2], postures_only=True)      # warm-up
            solved = run(session, queries, "auto")
            with_motions(session, [q[:3] for q in solved if q[3] == 2][:args.motions])


if __name__ == "__main__":
    main()

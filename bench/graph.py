"""The manipulation graph: time to the first plan with 0, 1, 2 and 3 grasp changes, and how lazy the search is.

The 24 L-bracket queries of bench/pickplace.py (seed 0) in one warm process (databases,
robot, IK pool loaded; posture level, no motions): ``plan_manipulation`` under ``auto``
(plans with 0 or 1 grasp change here, whatever is cheapest) and, on the first 8 queries,
under forced sequences of 2 and 3 changes (``place-regrasp+handover``,
``handover+place-regrasp``, ``place-regrasp+place-regrasp+handover``); every plan run through `dualarm check`'s ``check_plan``. Then ``--motions N``
queries under ``auto`` with the motion layer planning every edge the search takes.
Reported per run: plans found by number of grasp changes, plans failing the check, median
and worst time to the first plan (s, the call to ``plan_manipulation``: wall, and the
process's CPU time beside it, with the load average, because the machine may be shared),
and the edges the lazy search evaluated (took from its queue and checked) against the
edges of the whole graph of the query (``ManipulationGraph.edge_count``).

Run: ``.venv/bin/python bench/graph.py [--motions N]`` (a few minutes).
"""

from __future__ import annotations

import argparse
import os
import sys
import time
from pathlib import Path

import numpy as np

sys.path.insert(0, str(Path(__file__).resolve().parent))

import pickplace as triple  # noqa: E402  (the same queries and scene)
from dualarm_cli.errors import NoSolution  # noqa: E402
from dualarm_cli.planning import graph as manipulation  # noqa: E402
from dualarm_cli.planning.pickplace import PickPlaceSession  # noqa: E402

RUNS = (("auto", None), ("place-regrasp+handover", 8), ("handover+place-regrasp", 8), ("place-regrasp+place-regrasp+handover", 8))


class Counting(manipulation.ManipulationGraph):
    """The graph of the library, remembered so the benchmark can read its counters after the search."""

    last = None

    def __init__(self, *args, **kwargs):
        super().__init__(*args, **kwargs)
        Counting.last = self


def changes(strategy: str) -> int:
    return 0 if strategy in ("right", "left", "both") else len(strategy.split("+"))


def main() -> None:
    parser = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    parser.add_argument("--motions", type=int, default=3, help="queries planned with motions under auto (0: none)")
    parser.add_argument("--only", default=None, help="run only this strategy of the posture-level runs")
    args = parser.parse_args()
    triple.ensure_databases()
    queries = triple.pairs(np.random.default_rng(0))
    manipulation.ManipulationGraph = Counting
    print(f"manipulation graph, demo cell, {triple.PART}: {len(queries)} start/goal pairs of bench/pickplace.py, "
          f"2 IK workers, posture level (no motions); load average {os.getloadavg()[0]:.1f}")
    with PickPlaceSession(triple.OBJECT_DB, triple.SCENE) as session:     # what plan-pickplace loads, loaded once
        session.plan(queries[0][1], queries[0][2], postures_only=True)      # warm-up
        for strategy, first in [r for r in RUNS if args.only in (None, r[0])]:
            by_changes: dict[int, list[tuple[float, float]]] = {}
            invalid, failed, ratios = 0, [], []
            for label, T_start, T_goal in queries[:first]:
                cpu = time.process_time()
                seconds, result, reason, report = triple.solve_and_check(session, T_start, T_goal, strategy)
                cpu = time.process_time() - cpu        # includes the check; the IK workers' CPU not counted
                graph = Counting.last
                ratios.append((graph.evaluated, graph.edge_count()))
                if result is None:
                    failed.append(f"{label} ({seconds:.1f} s): {reason[-160:]}")
                    continue
                by_changes.setdefault(changes(result.strategy), []).append((seconds, cpu))
                invalid += not report.ok
            found = sum(len(v) for v in by_changes.values())
            print(f"  {strategy}: solved {found}/{len(queries[:first])}, failing check {invalid}, "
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
        if args.motions:
            times = []
            for label, T_start, T_goal in queries[:args.motions]:
                started, cpu = time.perf_counter(), time.process_time()
                try:
                    plan = session.plan(T_start, T_goal)
                    outcome = f"{plan.strategy}, {plan.motion.duration:.2f} s of motion"
                except NoSolution as exc:
                    outcome = f"no plan: {exc.reason[-120:]}"
                times.append(time.perf_counter() - started)
                print(f"  with motions, {label}: {outcome}; first plan after {times[-1]:.1f} s "
                      f"(CPU {time.process_time() - cpu:.1f} s), {Counting.last.evaluated} edges evaluated, "
                      f"{len(Counting.last.motions)} edge motions planned, load average {os.getloadavg()[0]:.1f}")
            print(f"  with motions: median {np.median(times):.1f} s to the first plan")


if __name__ == "__main__":
    main()

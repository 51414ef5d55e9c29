"""What the clearance margins cost and keep (docs/clearance.md), on bench/motion.py's 25 queries with motions.

The make-demo query and the 24 L-bracket start/goal pairs of bench/pickplace.py, ``--strategy
auto``, one :class:`PickPlaceSession` per variant (2 IK workers): the scene's margins replaced by
the variant's (``defaults``: :class:`ClearanceParams`; ``zero``: every class 0, the continuous
bound's eps kept; ``eps=X``: the defaults with another eps). Reported per variant: solved
queries, planning time (wall and this process's CPU) median and worst, configurations checked
(every CollisionChecker query counted), segments with a tighter margin; and over every plan, the
smallest clearance of each class measured by tests/clearance_sweep.py (coal distances every
``--step`` rad, written apart from the motion layer) and the smallest margin it was judged against.

Run: ``nice .venv/bin/python bench/clearance.py [--variants defaults,zero] [--queries N] [--step 0.004]``
(about 10 minutes a variant on 2 shared cores).
"""

from __future__ import annotations

import argparse
import os
import sys
import time
from dataclasses import replace
from pathlib import Path

import numpy as np

sys.path.insert(0, str(Path(__file__).resolve().parent))
sys.path.insert(0, str(Path(__file__).resolve().parents[1] / "tests"))

import clearance_sweep  # noqa: E402
import pickplace as triple  # noqa: E402
from dualarm_cli.errors import NoSolution  # noqa: E402
from dualarm_cli.params import ClearanceParams  # noqa: E402
from dualarm_cli.planning.graph.postures import PostureSearch  # noqa: E402
from dualarm_cli.planning.pickplace import PickPlaceSession  # noqa: E402
from dualarm_cli.robot.collision import CollisionChecker, scene_obstacles  # noqa: E402

CHECKED = [0]
_collides = CollisionChecker.collides_masked


def _counted(self, q, *args, **kwargs):
    CHECKED[0] += len(np.atleast_2d(q))
    return _collides(self, q, *args, **kwargs)


def variant(name: str) -> ClearanceParams:
    if name == "defaults":
        return ClearanceParams()
    if name == "zero":
        return ClearanceParams(**{ClearanceParams.field_of(c): 0.0 for c in ClearanceParams().margins()})
    if name.startswith("eps="):
        return ClearanceParams(sample_clearance=float(name[4:]))
    raise SystemExit(f"unknown variant {name!r}: defaults, zero or eps=METRES")


def run(name: str, queries, step: float) -> None:
    clearance = variant(name)
    rows, smallest = [], {}
    with PickPlaceSession(triple.OBJECT_DB, triple.SCENE, workers=2) as session:
        session.scene = replace(session.scene, clearance=clearance)
        session.search = PostureSearch(session.robot, scene_obstacles(session.scene), session.db, session.ik,
                                       session.search.params, clearance=clearance)
        checker = session.search.checker
        session.plan(queries[0][1], queries[0][2], "auto", postures_only=True)     # warm-up
        for label, T_start, T_goal in queries:
            CHECKED[0] = 0
            wall, cpu = time.perf_counter(), time.process_time()
            try:
                plan = session.plan(T_start, T_goal, "auto")
            except NoSolution as exc:
                rows.append((label, False, time.perf_counter() - wall, time.process_time() - cpu, CHECKED[0], 0))
                print(f"  {name:<9} {label:<22} no plan  {rows[-1][2]:7.2f} s  {exc.reason[:150]}", flush=True)
                continue
            wall, cpu = time.perf_counter() - wall, time.process_time() - cpu
            answer = plan.to_json()
            tighter = sum("margins" in s for s in answer["motion"]["segments"])
            rows.append((label, True, wall, cpu, CHECKED[0], tighter))
            for c, (d, m, where) in clearance_sweep.smallest(answer, checker, session.robot).items():
                if c not in smallest or d - m < smallest[c][0] - smallest[c][1]:
                    smallest[c] = (d, m, f"{label}: {where}")
            print(f"  {name:<9} {label:<22} {plan.strategy:<16} {wall:7.2f} s wall {cpu:7.2f} s CPU "
                  f"{CHECKED[0]:8d} configurations, {tighter} segments with a tighter margin", flush=True)
    solved = [r for r in rows if r[1]]
    walls = np.array([r[2] for r in solved]) if solved else np.zeros(1)
    cpus = np.array([r[3] for r in solved]) if solved else np.zeros(1)
    print(f"{name}: {len(solved)}/{len(rows)} solved; planning wall median {np.median(walls):.2f} s, worst "
          f"{walls.max():.2f} s; CPU median {np.median(cpus):.2f} s, worst {cpus.max():.2f} s; configurations "
          f"median {int(np.median([r[4] for r in solved] or [0]))}; segments with a tighter margin "
          f"{sum(r[5] for r in solved)}; load {', '.join(f'{x:.1f}' for x in os.getloadavg())}")
    for c, (d, m, where) in sorted(smallest.items()):
        print(f"  {c:<18} smallest clearance {d * 1000:7.3f} mm against a margin of {m * 1000:4.1f} mm  ({where})")


def main() -> None:
    parser = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    parser.add_argument("--variants", default="defaults,zero")
    parser.add_argument("--queries", type=int, default=None)
    parser.add_argument("--step", type=float, default=0.004, help="rad between the clearance sweep's samples")
    args = parser.parse_args()
    clearance_sweep.STEP = args.step
    CollisionChecker.collides_masked = _counted
    triple.ensure_databases()
    queries = [triple.demo_query(), *triple.pairs(np.random.default_rng(0))][:args.queries]
    print(f"load average at the start: {', '.join(f'{x:.1f}' for x in os.getloadavg())} (2 cores); "
          f"{len(queries)} queries; clearance sweep every {args.step} rad")
    for name in args.variants.split(","):
        run(name, queries, args.step)


if __name__ == "__main__":
    main()

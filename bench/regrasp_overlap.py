"""The put-down and regrasp with the other hand, both arms at once (issue 22): executed duration with the regrasping
arm's approach allowed beside the other arm's retreat (``schedule.CONCURRENT`` as it is) against without that pair
(main's scheduler before it), the same planned motions scheduled twice in one run, each checked by `dualarm check`.

The queries: the make-demo query and the 24 pairs of bench/pickplace.py, planned with a forced strategy (default
``place-regrasp``; the 25 ``auto`` plans of bench/motion.py contain no put-down and regrasp). Counted: plans, those
whose put-down is taken again by the other hand (the only ones the pair can change), their durations both ways.

Run: ``nice .venv/bin/python bench/regrasp_overlap.py [--queries N] [--strategy S] [--time-limit S]``.
"""

from __future__ import annotations

import argparse
import json
import sys
import time
from dataclasses import replace
from pathlib import Path

import numpy as np

sys.path.insert(0, str(Path(__file__).resolve().parent))

import pickplace as triple  # noqa: E402  (the same queries and scene)
from dualarm_cli.check import check_plan  # noqa: E402
from dualarm_cli.errors import NoSolution  # noqa: E402
from dualarm_cli.motion import schedule as scheduler  # noqa: E402
from dualarm_cli.motion.records import Motion  # noqa: E402
from dualarm_cli.planning import pickplace  # noqa: E402

NEW = ("approach", "retreat")
CAPTURED: list = []


def keep(executed):
    def wrapped(planner, motions, clock=None):
        CAPTURED.append((planner, list(motions)))
        return executed(planner, motions, clock)
    return wrapped


pickplace.scheduled_motion = keep(pickplace.scheduled_motion)


def other_hand_regrasps(plan) -> int:
    """The put-downs of ``plan`` taken again by another hand: consecutive steps both resting at one pose with
    disjoint holders."""
    steps = plan.steps
    return sum(1 for a, b in zip(steps, steps[1:]) if a.name.startswith("regrasp_place") and b.holding
               and not set(a.holding) & set(b.holding))


def scheduled(session, plan, pairs) -> tuple[float, bool, float]:
    """The captured motions of ``plan`` scheduled with ``CONCURRENT = pairs``: duration, `dualarm check`, seconds."""
    planner, motions = CAPTURED[-1]
    period = planner.segments.params.control_period
    saved, scheduler.CONCURRENT = scheduler.CONCURRENT, pairs
    started = time.perf_counter()
    try:
        segments = scheduler.schedule(planner.segments, motions, period)
    finally:
        scheduler.CONCURRENT = saved
    seconds = time.perf_counter() - started
    motion = Motion(plan.motion.joint_names, segments, period)
    plan = replace(plan, motion=motion, steps=pickplace.steps_on_motion(session.robot, plan.steps, motion))
    ok = check_plan(json.loads(json.dumps(plan.to_json())), scene=triple.SCENE).ok
    return float(motion.duration), ok, seconds


def main() -> None:
    ap = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    ap.add_argument("--queries", type=int, default=None)
    ap.add_argument("--strategy", default="place-regrasp")
    ap.add_argument("--time-limit", type=float, default=60.0)
    args = ap.parse_args()
    triple.ensure_databases()
    queries = [triple.demo_query(), *triple.pairs(np.random.default_rng(0))][:args.queries]
    branch, without = scheduler.CONCURRENT, scheduler.CONCURRENT - {NEW}
    print(f"--strategy {args.strategy}, {len(queries)} queries; without {NEW}: {sorted(without)}")
    print(f"  {'query':<22} {'other':>5} {'without s':>9} {'with s':>7} {'short':>6}  check  sched s")
    rows = []
    with pickplace.PickPlaceSession(triple.OBJECT_DB, triple.SCENE, workers=2) as session:
        for label, T_start, T_goal in queries:
            try:
                plan = session.plan(T_start, T_goal, args.strategy, time_limit=args.time_limit)
            except NoSolution as exc:
                print(f"  {label:<22} no plan: {exc.reason[:100]}")
                continue
            other = other_hand_regrasps(plan)
            (d0, ok0, s0), (d1, ok1, s1) = scheduled(session, plan, without), scheduled(session, plan, branch)
            rows.append((other, d0, d1, ok0, ok1))
            print(f"  {label:<22} {other:5d} {d0:9.2f} {d1:7.2f} {1 - d1 / d0:6.1%}  {'pass' if ok0 else 'FAIL'}/"
                  f"{'pass' if ok1 else 'FAIL'}  {s0:.1f}/{s1:.1f}  {plan.strategy}", flush=True)
    other = [r for r in rows if r[0]]
    print(f"  plans {len(rows)}/{len(queries)}; with a put-down taken by the other hand {len(other)}; "
          f"passing check without/with {sum(r[3] for r in rows)}/{sum(r[4] for r in rows)}")
    if other:
        d0, d1 = np.array([r[1] for r in other]), np.array([r[2] for r in other])
        print(f"  those: median {np.median(d0):.2f} s without, {np.median(d1):.2f} s with; shorter by median "
              f"{np.median(1 - d1 / d0):.1%} (range {np.min(1 - d1 / d0):.1%}..{np.max(1 - d1 / d0):.1%})")


if __name__ == "__main__":
    main()

"""Motions of whole plans in the demo cell: plans with motions, planning time, durations, validity-check cost.

The 24 L-bracket start/goal pairs of bench/pickplace.py (seed 0) and the demo's own query
(`make demo`: from (0.7, -0.7) on the table into the tray), ``--strategy auto``, in one warm
process (databases, robot, IK pool loaded). For each: the posture path of the manipulation
graph, then its motion (``plan_motion_of``: start, every edge, the retreat) timed alone,
the plan checked by `dualarm check`'s ``check_plan``; as plan-pickplace does, a failing
motion stage makes ``auto`` try the other strategies' paths (a stopgap until the graph
drops the failing edge itself). Strategies are counted as planned with motions. Reported: plans with motions, plans
passing the check, motion planning time per plan (median, worst), the trajectory's duration,
OMPL queries that needed RRT-Connect (the straight joint line was not free).

Then the cost of one validity check: configurations of the demo plan's transfer (the
object in the right hand) checked (a) one at a time through the segment's checker as
OMPL's state validity callback calls it, (b) in the batches OMPL's motion checks send
(every 0.05 rad of a motion), (c) a plain Python loop of ``pinocchio.computeCollisions``
on the same geometry model, pairs and configurations (the baseline).

Run: ``.venv/bin/python bench/motion.py`` (about 1 minute; builds the databases first if missing).
"""

from __future__ import annotations

import os
import sys
import time
from pathlib import Path

import numpy as np
import pinocchio as pin

sys.path.insert(0, str(Path(__file__).resolve().parent))

import pickplace as triple  # noqa: E402  (the same queries and scene)
from dualarm_cli.db.hdf5 import read_database  # noqa: E402
from dualarm_cli.errors import NoSolution  # noqa: E402
from dualarm_cli.io.robotfile import load_robot_spec  # noqa: E402
from dualarm_cli.io.scene import load_scene  # noqa: E402
from dualarm_cli.motion.planner import MotionPlanner  # noqa: E402
from dualarm_cli.params import GraphParams  # noqa: E402
from dualarm_cli.motion.validity import SegmentCheck, densify  # noqa: E402
from dualarm_cli.check import check_plan  # noqa: E402
from dualarm_cli.planning.graph import plan_manipulation  # noqa: E402
from dualarm_cli.planning.pickplace import motion_with_fallback, plan_steps  # noqa: E402
from dualarm_cli.planning.plan import ObjectRef, Plan, RobotRef  # noqa: E402
from dualarm_cli.planning.postures import PostureSearch  # noqa: E402
from dualarm_cli.robot.collision import scene_obstacles  # noqa: E402
from dualarm_cli.robot.model import load_robot  # noqa: E402
from dualarm_cli.robot.parallel import ParallelIK  # noqa: E402


def demo_query() -> tuple[str, np.ndarray, np.ndarray]:
    obj, tray = read_database(triple.OBJECT_DB, "object"), read_database(triple.TRAY_DB, "environment")
    from dualarm_cli.placement.planner import plan_place

    goal = plan_place(obj, tray, triple.T_WORLD_TRAY, np.array([0.0, 0.0, 0.01]), top=1).placements[0].T_world_object
    start = np.eye(4)
    start[:3, 3] = [0.7, -0.7, -0.1499]
    return "make demo", start, goal


def validity_cost(search: PostureSearch, robot, planner: MotionPlanner, postures) -> None:
    """(a) one at a time, (b) in motion-check batches, (c) Python loop of computeCollisions; same configurations."""
    pick = postures[0]
    q0 = planner.configuration(pick)
    side = next(iter(pick.arms))
    grip = planner._grips(pick)[side]
    arm = robot.arms[side].q_index
    check = SegmentCheck(search.checker, q0, arm, {side: np.linalg.inv(grip.T_object_tool)}, None, (side,))
    rng = np.random.default_rng(0)
    lo, hi = robot.model.lowerPositionLimit[arm], robot.model.upperPositionLimit[arm]
    ends = rng.uniform(lo, hi, (40, 7))
    ends[::2] = q0[arm] + rng.normal(0, 0.3, (20, 7))      # half near the pick posture, half anywhere
    ends = np.clip(ends, lo, hi)
    samples = np.concatenate([densify(np.stack([q0[arm], e]), 0.05) for e in ends])
    started = time.perf_counter()
    for q in samples:
        check.collides(q[None])
    one = (time.perf_counter() - started) / len(samples)
    started = time.perf_counter()
    for e in ends:
        check.collides(densify(np.stack([q0[arm], e]), 0.05))
    batched = (time.perf_counter() - started) / len(samples)
    checker = search.checker
    mask = check._mask
    gm = checker.geometry_model
    gd = pin.GeometryData(gm)
    for k in range(len(gm.collisionPairs)):
        gd.activateCollisionPair(k) if mask[k] else gd.deactivateCollisionPair(k)
    data = checker.model.createData()
    full = check.full(samples)
    q_full = checker.full_configuration(full, check.object_poses(full))
    started = time.perf_counter()
    base = [pin.computeCollisions(checker.model, data, gm, gd, x, True) for x in q_full]
    loop = (time.perf_counter() - started) / len(samples)
    agree = np.array_equal(np.array(base, bool), check.collides(samples))
    print(f"  validity check, object in the {side} hand, {len(samples)} configurations "
          f"({int(np.sum(base))} colliding; answers agree: {agree}):")
    print(f"    one at a time (OMPL's state validity callback): {one * 1e6:7.1f} us per configuration")
    print(f"    batched as OMPL's motion checks send them:       {batched * 1e6:7.1f} us per configuration")
    print(f"    Python loop of pinocchio.computeCollisions:      {loop * 1e6:7.1f} us per configuration "
          f"(baseline; {loop / batched:.1f}x the batched time)")


def main() -> None:
    triple.ensure_databases()
    queries = [demo_query(), *triple.pairs(np.random.default_rng(0))]
    spec = load_robot_spec("baxter")
    robot, db = load_robot(spec), read_database(triple.OBJECT_DB, "object", spec)
    scene = load_scene(triple.SCENE)
    part = ObjectRef(Path(str(db.attrs["mesh_path"])), float(db.attrs["mesh_scale"]), db.mesh.mass, db.mesh.com)
    times, durations, failures, invalid, posture_plans, rrt, strategies, fallbacks = [], [], [], 0, 0, [], {}, 0
    print(f"load average at the start: {', '.join(f'{x:.1f}' for x in os.getloadavg())} (2 cores)")
    print(f"motions, demo cell, {triple.PART}: the make-demo query and the {len(queries) - 1} pairs of "
          "bench/pickplace.py, --strategy auto, 2 IK workers")
    with ParallelIK(spec) as ik:
        search = PostureSearch(robot, scene_obstacles(scene), db, ik)
        planner = MotionPlanner(robot, search.checker, db.grasps)
        first = plan_manipulation(search, queries[0][1], queries[0][2])
        first, _ = motion_with_fallback(planner, search, robot.q_home, first, queries[0][1], queries[0][2], "auto",
                                        None, GraphParams(), 0)          # warm-up
        for label, T_start, T_goal in queries:
            try:
                result = plan_manipulation(search, T_start, T_goal, "auto")
            except NoSolution as exc:
                failures.append(f"{label}: no posture plan: {exc.reason[:120]}")
                continue
            posture_plans += 1
            queries_before, ompl_before = planner.queries, planner.ompl_queries
            started = time.perf_counter()
            original = result
            try:
                result, motion = motion_with_fallback(planner, search, robot.q_home, result, T_start, T_goal, "auto",
                                                      None, GraphParams(), 0)
            except NoSolution as exc:
                times.append(time.perf_counter() - started)
                failures.append(f"{label}: {result.strategy} posture plan, no motion: {exc.reason[:200]}")
                continue
            times.append(time.perf_counter() - started)
            durations.append(motion.duration)
            strategies[result.strategy] = strategies.get(result.strategy, 0) + 1
            fallbacks += result is not original
            rrt.append((planner.queries - queries_before, planner.ompl_queries - ompl_before))
            plan = Plan(result.strategy, RobotRef.from_spec(spec), part, scene.fixtures, T_start, T_goal,
                        plan_steps(robot, db.grasps, result), {}, motion)
            report = check_plan(plan.to_json(), scene=triple.SCENE)
            if not report.ok:
                invalid += 1
                failures.append(f"{label}: fails `dualarm check`: " + "; ".join(f.claim for f in report.failures))
        n = len(times)
        found = len(durations)
        print(f"  posture plans {posture_plans}/{len(queries)}; plans with motions {found}/{posture_plans}; "
              f"failing `dualarm check` {invalid}; strategies {strategies}; {fallbacks} of them another "
              "strategy's path after the graph's first choice had a failing motion stage")
        print(f"  motion planning time per plan: median {np.median(times):.3f} s, worst {max(times):.3f} s "
              f"(of {n} plans)")
        print(f"  trajectory duration: median {np.median(durations):.1f} s, range {min(durations):.1f}..{max(durations):.1f} s")
        rrt = np.array(rrt)
        print(f"  joint-space (transit and transfer) queries per plan: median {np.median(rrt[:, 0]):.0f}, of which "
              f"OMPL planned (the straight line collided): median {np.median(rrt[:, 1]):.0f}, worst {rrt[:, 1].max()}")
        for line in failures:
            print(f"  {line}")
        validity_cost(search, robot, planner, first.postures)
    print(f"  load average at the end: {', '.join(f'{x:.1f}' for x in os.getloadavg())} (2 cores)")


if __name__ == "__main__":
    main()

"""Collision checks per second: full Baxter configurations against the demo table and one fixture.

Random joint vectors for both arms (uniform within the limits, random jaw widths), checked for
self-collision (SRDF pairs removed) and collision with objects/fixtures/table.stl and
slot_holder.stl at their scenes/demo.toml poses. Reports checks per second for the batched
checker with 1 and 2 threads, on all samples (a check stops at the first colliding pair) and
on collision-free samples only (no early exit: the worst case), with a held part, next to a Python loop
of ``pinocchio.computeCollisions`` and a lower bound for a python-fcl pair loop. Then the sphere screen
(robot/screen.py) on the same samples in the same run: its own time per configuration, the share it proves
free alone, and the checker with it (screen, then coal for the rest) against the batched coal checker alone (the
thread's CPU time, the best of 3 runs each, taking turns). Last, the
samples of 60 random carried motions of the left arm about home (the continuous bound's, clearance margins): proved a window at a
time (SegmentCheck.proven, docs/collision.md) against the screen one by one and batched coal on the same samples, and
SegmentCheck.motion with and without the windows.

    .venv/bin/python bench/collision.py [--samples 20000] [--seed 0]
"""

from __future__ import annotations

import argparse
import os
import time
from pathlib import Path

import fcl
import numpy as np
import pinocchio as pin

from dualarm_cli.io.meshes import load_mesh
from dualarm_cli.io.robotfile import SIDES, load_robot_spec
from dualarm_cli.io.scene import load_scene
from dualarm_cli.robot.collision import CollisionChecker, scene_obstacles
from dualarm_cli.robot.model import load_robot

ROOT = Path(__file__).resolve().parents[1]


def rate(fn, n: int) -> float:
    t0 = time.perf_counter()
    fn()
    return n / (time.perf_counter() - t0)


def main() -> None:
    ap = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    ap.add_argument("--samples", type=int, default=20_000)
    ap.add_argument("--seed", type=int, default=0)
    args = ap.parse_args()
    robot = load_robot(load_robot_spec("baxter"))
    fixtures = [o for o in scene_obstacles(load_scene(ROOT / "scenes" / "demo.toml")) if o.name in ("table", "slot_holder")]
    rng = np.random.default_rng(args.seed)
    q_arm = {s: rng.uniform(robot.arms[s].lower, robot.arms[s].upper, (args.samples, 7)) for s in SIDES}
    width = {s: rng.uniform(robot.spec.arms[s].gripper.min_width, robot.spec.arms[s].gripper.max_width, args.samples)
             for s in SIDES}
    q = robot.configuration(q_arm, width)
    print(f"Baxter, {args.samples} random configurations, fixtures: table + slot_holder; "
          f"cores {os.cpu_count()}, load average {os.getloadavg()[0]:.2f}")
    checkers = {t: CollisionChecker(robot, fixtures, threads=t, screen=False) for t in (1, 2)}
    hit = checkers[1].collides(q)
    free = q[~hit]
    n_pairs = int(checkers[1].pair_mask().sum())
    print(f"{n_pairs} pairs checked per configuration ({len(checkers[1].self_pairs)} self, "
          f"{len(checkers[1].fixture_pairs)} robot-fixture); {100 * hit.mean():.1f}% of the samples collide")
    for t, checker in checkers.items():
        checker.collides(q[:10])
        print(f"batched checker, {t} thread(s): {rate(lambda: checker.collides(q), len(q)):9.0f} checks/s all samples, "
              f"{rate(lambda: checker.collides(free), len(free)):9.0f} checks/s collision-free samples")
    peg = load_mesh(ROOT / "objects" / "peg.stl")
    held = CollisionChecker(robot, fixtures, (peg.vertices, peg.faces), screen=False)
    T_tool_object = np.eye(4)
    T_tool_object[2, 3] = 0.03
    T_world_object = robot.tool_pose("right", q) @ T_tool_object
    held.collides(q[:10], T_world_object[:10], holding=("right",))
    print(f"with objects/peg.stl held by the right hand ({int(held.pair_mask(holding=('right',)).sum())} pairs), "
          f"1 thread: {rate(lambda: held.collides(q, T_world_object, holding=('right',)), len(q)):9.0f} checks/s all samples")
    sphere_screen(robot, fixtures, q, free, checkers[1], (peg.vertices, peg.faces), T_world_object)
    motion_windows(robot, fixtures, (peg.vertices, peg.faces), args.seed)
    c = checkers[1]
    gm = c.geometry_model
    data, gd = c.model.createData(), gm.createData()
    loop = rate(lambda: [pin.computeCollisions(c.model, data, gm, gd, qk, True) for qk in free], len(free))
    print(f"python loop of pinocchio.computeCollisions: {loop:9.0f} checks/s collision-free samples")
    # python-fcl would need one Python-level call per pair (the SRDF filter rules out its
    # broad-phase self-check without a Python callback): time the cheapest such call
    a, b = fcl.CollisionObject(fcl.Box(0.1, 0.1, 0.1)), fcl.CollisionObject(fcl.Box(0.1, 0.1, 0.1), fcl.Transform(np.array([1.0, 0, 0])))
    request, calls = fcl.CollisionRequest(), 20_000
    per_call = 1.0 / rate(lambda: [fcl.collide(a, b, request, fcl.CollisionResult()) for _ in range(calls)], calls)
    print(f"python-fcl, one box-box call: {per_call * 1e6:.2f} us -> at most {1 / (per_call * n_pairs):9.0f} "
          "checks/s for the same pairs (placements not even counted)")


def best(fns: dict, n: int, repeats: int = 3) -> dict:
    """CPU seconds of this thread per item of each of ``fns`` (name -> callable over ``n`` items, all its work on this
    thread: the screen, and coal's batched checker with 1 thread): the best of ``repeats`` runs, the callables taking
    turns (on a shared machine the CPU time is what the load disturbs least, and the best run the one least disturbed,
    for each alike; the thread's own time leaves out the 2-thread checker's idle OpenMP workers, which spin for a
    while after each parallel call and would be charged to whatever runs next)."""
    times = {name: np.inf for name in fns}
    for _ in range(repeats):
        for name, fn in fns.items():
            t0 = time.thread_time()
            fn()
            times[name] = min(times[name], (time.thread_time() - t0) / n)
    return times


def sphere_screen(robot, fixtures, q, free, coal_only, peg, T_world_object) -> None:
    """The screen alone, the checker with it, and the batched coal checker without it, on the same samples (each the
    best of 3 runs, taking turns)."""
    screened = CollisionChecker(robot, fixtures)
    mask = screened.pair_mask()
    screened.screen.free(q[:10], None, mask, screened.margins())
    for label, sample in (("all samples", q), ("collision-free samples", free)):
        times = best({"screen": lambda: screened.screen.free(sample, None, mask, screened.margins()),
                      "with": lambda: screened.collides(sample), "coal": lambda: coal_only.collides(sample)}, len(sample))
        t_screen, t_with, t_coal = times["screen"], times["with"], times["coal"]
        decided = screened.screen.free(sample, None, mask, screened.margins()).mean()
        print(f"sphere screen, {label}: {t_screen * 1e6:6.2f} CPU us per configuration alone ({t_coal / t_screen:.1f}x "
              f"faster than batched coal's {t_coal * 1e6:.2f} us), proves {decided:.1%} free alone; "
              f"checker with the screen {t_with * 1e6:6.2f} us ({t_coal / t_with:.1f}x)")
    held = CollisionChecker(robot, fixtures, peg)
    plain = CollisionChecker(robot, fixtures, peg, screen=False)
    hold = held.pair_mask(holding=("right",))
    held.collides_masked(q[:10], hold, T_world_object[:10])
    t_with = 1 / rate(lambda: held.collides_masked(q, hold, T_world_object), len(q))
    t_coal = 1 / rate(lambda: plain.collides_masked(q, hold, T_world_object), len(q))
    decided = held.screen.free(q, T_world_object, hold, held.margins()).mean()
    print(f"with the peg held: checker with the screen {t_with * 1e6:6.2f} us, coal alone {t_coal * 1e6:6.2f} us "
          f"per configuration ({t_coal / t_with:.1f}x); the screen proves {decided:.0%} free alone")


def motion_windows(robot, fixtures, peg, seed: int) -> None:
    """A motion's samples proved a window at a time, one by one, by coal; and whole motion verdicts with and without."""
    from dualarm_cli.motion.validity import SegmentCheck
    from dualarm_cli.params import ClearanceParams

    checker = CollisionChecker(robot, fixtures, peg, clearance=ClearanceParams())
    plain = CollisionChecker(robot, fixtures, peg, clearance=ClearanceParams(), screen=False)
    side = "left"                          # the peg 8 cm out of the left tool, motions about home (as plans start)
    grip = np.eye(4)
    grip[:3, 3] = [0.0, 0.0, 0.08]
    joints = robot.arms[side].q_index
    check = SegmentCheck(checker, robot.q_home.copy(), joints, {side: grip}, None, (side,))
    generator = np.random.default_rng(seed)
    low, high = robot.arms[side].lower, robot.arms[side].upper
    ends = np.clip(robot.q_home[joints] + generator.normal(0, 0.6, (2, 60, 7)), low, high)
    lines = [check.samples(np.stack(pair)) for pair in zip(ends[0], ends[1])]
    full = [check.full(x) for x in lines]
    poses = [check.object_poses(x) for x in full]
    n = sum(len(x) for x in lines)
    check.proven(lines[0])
    t_windows = 1 / rate(lambda: [check.proven(x) for x in lines], n)
    proved = sum(int(check.proven(x).sum()) for x in lines)
    margins = checker.margins(check.context)
    t_one = 1 / rate(lambda: [checker.screen.free(f, T, check._mask, margins) for f, T in zip(full, poses)], n)
    one = sum(int(checker.screen.free(f, T, check._mask, margins).sum()) for f, T in zip(full, poses))
    t_coal = 1 / rate(lambda: [plain.collides_masked(f, check._mask, T, check.context) for f, T in zip(full, poses)], n)
    verdicts = lambda: [check.motion(x[[0, -1]]).free for x in lines]    # noqa: E731
    t_motion = 1 / rate(verdicts, len(lines))
    with_windows = verdicts()
    proven, check.proven = check.proven, lambda x, windowed=True: np.zeros(len(x), bool)
    t_plain = 1 / rate(verdicts, len(lines))
    same = verdicts() == with_windows
    check.proven = proven
    print(f"a carried motion's samples ({n} of 60 motions, clearance margins): windows {t_windows * 1e6:5.2f} us a sample "
          f"({proved / n:.0%} proved), the screen one by one {t_one * 1e6:5.2f} us ({one / n:.0%}), batched coal "
          f"{t_coal * 1e6:5.2f} us ({t_coal / t_windows:.1f}x the windows' time); SegmentCheck.motion "
          f"{t_motion * 1e3:6.2f} ms a motion with the windows, {t_plain * 1e3:6.2f} ms without "
          f"({t_plain / t_motion:.1f}x; {sum(with_windows)} of 60 free, verdicts the same: {same})")


if __name__ == "__main__":
    main()

"""IK benchmark after the TRAC-IK protocol, on Baxter's right arm.

10,000 targets from forward kinematics of uniformly random joint vectors within the limits,
tolerance 1e-5 m and 1e-5 rad. Reports success and microseconds per solve (wall time of the
batch divided by its size) of dualarm's batched solver with 1 and 2 workers, next to a
textbook per-target pinocchio CLIK loop (damped least squares, random restarts) run in the
same process, and the time to reject 10,000 targets out of reach.

    .venv/bin/python bench/ik.py [--targets 10000] [--baseline-targets 1000] [--seed 0]
"""

from __future__ import annotations

import argparse
import os
import time

import numpy as np
import pinocchio as pin

from dualarm_cli.io.robotfile import load_robot_spec
from dualarm_cli.params import IKParams
from dualarm_cli.robot.ik import solve_ik
from dualarm_cli.robot.kinematics import fk
from dualarm_cli.robot.model import load_robot
from dualarm_cli.robot.parallel import ParallelIK

TOL = 1e-5
PARAMS = IKParams(tol_position=TOL, tol_rotation=TOL, restarts=100)


def clik(arm, T_world_tool: np.ndarray, rng: np.random.Generator, restarts: int = 100,
         iterations: int = 100, damping: float = 1e-6) -> tuple[bool, np.ndarray]:
    """The textbook loop, one target: log6 error, frame Jacobian, damped least squares, clamp, restart."""
    model, data, frame = arm.model, arm.data, arm.tool_frame_id
    target = pin.SE3(T_world_tool)
    q = 0.5 * (arm.lower + arm.upper)
    for _ in range(restarts + 1):
        for _ in range(iterations):
            pin.framesForwardKinematics(model, data, q)
            current = data.oMf[frame]
            err = pin.log6(current.actInv(target)).vector  # in the tool frame
            if np.linalg.norm(err[:3]) < TOL and np.linalg.norm(err[3:]) < TOL:
                return True, q
            J = pin.computeFrameJacobian(model, data, q, frame, pin.LOCAL)
            J = pin.Jlog6(current.actInv(target)) @ J
            dq = J.T @ np.linalg.solve(J @ J.T + damping * np.eye(6), err)
            q = np.clip(q + dq, arm.lower, arm.upper)
        q = rng.uniform(arm.lower, arm.upper)
    return False, q


def main() -> None:
    ap = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    ap.add_argument("--targets", type=int, default=10_000)
    ap.add_argument("--baseline-targets", type=int, default=1_000, help="targets the slow baseline solves")
    ap.add_argument("--seed", type=int, default=0)
    args = ap.parse_args()
    spec = load_robot_spec("baxter")
    arm = load_robot(spec).arms["right"]
    rng = np.random.default_rng(args.seed)
    q_true = rng.uniform(arm.lower, arm.upper, (args.targets, 7))
    T = fk(arm.chain, q_true)
    print(f"Baxter right arm, {args.targets} FK targets of uniform random joint vectors, tolerance {TOL} m / {TOL} rad")
    print(f"cores: {os.cpu_count()}, load average: {os.getloadavg()[0]:.2f}")

    rows = []
    for workers in (1, 2):
        with ParallelIK(spec, workers) as solver:
            t0 = time.perf_counter()
            solver.solve("right", T[:1000], PARAMS, seed=args.seed)  # first call: pool start-up
            first = time.perf_counter() - t0
            t0, c0 = time.perf_counter(), time.process_time()
            res = solver.solve("right", T, PARAMS, seed=args.seed)
            wall, cpu = time.perf_counter() - t0, time.process_time() - c0
        us = wall / args.targets * 1e6
        rows.append((workers, res, us))
        own_cpu = f"; CPU time of this process {cpu / args.targets * 1e6:.1f} us/solve" if workers == 1 else ""
        print(f"dualarm  workers={workers}: success {100 * res.ok.mean():.2f}%  {us:6.1f} us/solve  "
              f"{us * workers:6.1f} us/solve/core  (mean seeds {res.seeds.mean():.2f}; first 1000 targets "
              f"incl. pool start {first:.2f} s{own_cpu})")

    n_base = min(args.baseline_targets, args.targets)
    base_rng = np.random.default_rng(args.seed)
    t0, c0 = time.perf_counter(), time.process_time()
    ok = [clik(arm, T[k], base_rng)[0] for k in range(n_base)]
    base_us = (time.perf_counter() - t0) / n_base * 1e6
    base_cpu = (time.process_time() - c0) / n_base * 1e6
    print(f"baseline pinocchio CLIK (per target, first {n_base} targets): success {100 * np.mean(ok):.2f}%  "
          f"{base_us:7.1f} us/solve (CPU {base_cpu:.1f} us/solve)")
    print(f"speed-up over the baseline, one core: {base_us / rows[0][2]:.1f}x; two workers: {base_us / rows[1][2]:.1f}x")
    print("reference: TRAC-IK 99.83% at 370 us/solve on this arm; aim <= 37 us/solve/core at >= 99.5%")

    # out of reach: tool 1.05 .. 2 times the reach (to the wrist, plus the tool offset) from the
    # shoulder, random directions, the rotations of the reachable targets
    d = rng.normal(size=(args.targets, 3))
    d /= np.linalg.norm(d, axis=1, keepdims=True)
    reach = arm.chain.reach + np.linalg.norm(arm.chain.p_tool)
    far = T.copy()
    far[:, :3, 3] = arm.chain.shoulder + d * reach * rng.uniform(1.05, 2.0, (args.targets, 1))
    t0 = time.perf_counter()
    res = solve_ik(arm.chain, far, PARAMS, seed=args.seed)
    wall = time.perf_counter() - t0
    print(f"{args.targets} targets out of reach rejected: {res.out_of_reach.sum()} in {wall * 1e3:.2f} ms "
          f"({wall / args.targets * 1e6:.2f} us each)")

    # tool at 0.98 x the reach, random directions and rotations: most are unreachable, some
    # pass the wrist test and then cost the whole restart budget (what planning defaults bound)
    hard = T[:1000].copy()
    hard[:, :3, 3] = arm.chain.shoulder + d[:1000] * reach * 0.98
    for params, name in ((PARAMS, "benchmark (100 restarts)"), (IKParams(), "planning defaults (20 restarts)")):
        t0 = time.perf_counter()
        res = solve_ik(arm.chain, hard, params, seed=args.seed)
        wall = time.perf_counter() - t0
        print(f"1000 targets at 0.98 x reach, {name}: {100 * res.ok.mean():.1f}% solved, "
              f"{res.out_of_reach.sum()} rejected by the wrist test, {wall / 1000 * 1e6:.0f} us each")


if __name__ == "__main__":
    main()

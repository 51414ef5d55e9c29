"""Grasp databases and regrasp set: build time per part in objects/ with Baxter, and the counts.

    .venv/bin/python bench/grasps.py [--workers N] [PART ...]

Default build parameters (dualarm_cli/params.py), seed 0. Times are wall-clock seconds of
each stage of `build_object_database`, measured stage by stage with the same functions.
"""

from __future__ import annotations

import argparse
import os
import sys
import time
from pathlib import Path

import numpy as np

ROOT = Path(__file__).resolve().parents[1]
sys.path.insert(0, str(ROOT))

from dualarm_cli.builder import BuildParams  # noqa: E402
from dualarm_cli.geometry.clusters import cluster_mesh  # noqa: E402
from dualarm_cli.grasping.candidates import ANTIPODAL, plan_grasps  # noqa: E402
from dualarm_cli.robot.hand import load_hand  # noqa: E402
from dualarm_cli.robot.model import load_robot  # noqa: E402
from dualarm_cli.io.meshes import load_mesh  # noqa: E402
from dualarm_cli.io.robotfile import SIDES, load_robot_spec  # noqa: E402
from dualarm_cli.planning.regrasp_set import (handover_poses, hands_free_table, reachability,  # noqa: E402
                                              rest_clearance, rest_poses)


def bench_part(path: Path, robot, hands, params: BuildParams, workers: int) -> dict:
    mesh = load_mesh(path)
    row = {"part": path.stem}
    t0 = time.perf_counter()
    clusters = cluster_mesh(mesh.vertices, mesh.faces, "object", params.cluster)
    t1 = time.perf_counter()
    grasps = {side: plan_grasps(mesh, clusters, hands[side], params.grasp, seed=params.seed) for side in SIDES}
    t2 = time.perf_counter()
    T_world_object = handover_poses(params.regrasp)
    reach = {side: reachability(robot, side, grasps[side], T_world_object, (mesh.vertices, mesh.faces),
                                params.grasp, workers, params.seed, params.ik) for side in SIDES}
    t3 = time.perf_counter()
    free = hands_free_table(hands, grasps, params.grasp)
    t4 = time.perf_counter()
    T_rest, _ = rest_poses(mesh)
    for side in SIDES:
        rest_clearance(hands[side], grasps[side], T_rest, params.grasp)
    t5 = time.perf_counter()
    pairs_at_some_pose = 0
    for m in range(len(T_world_object)):
        r, _ = reach["right"].at(m)
        l, _ = reach["left"].at(m)
        pairs_at_some_pose += int(free[np.ix_(r, l)].sum())
    row.update(clusters=t1 - t0, grasps=t2 - t1, reach=t3 - t2, pairs=t4 - t3, rests=t5 - t4, total=t5 - t0,
               g_r=grasps["right"].count, g_r_anti=int(np.sum(grasps["right"].source == ANTIPODAL)),
               g_l=grasps["left"].count, g_l_anti=int(np.sum(grasps["left"].source == ANTIPODAL)),
               poses=len(T_world_object), reach_r=reach["right"].count, reach_l=reach["left"].count,
               free=int(free.sum()), handovers=pairs_at_some_pose, rests_n=len(T_rest))
    return row


def main() -> None:
    parser = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    parser.add_argument("parts", nargs="*", help="part names in objects/ (default: all)")
    parser.add_argument("--workers", type=int, default=os.cpu_count() or 1)
    args = parser.parse_args()
    robot = load_robot(load_robot_spec("baxter"))
    hands = {side: load_hand(robot, side) for side in SIDES}
    params = BuildParams(workers=args.workers)
    paths = [ROOT / "objects" / f"{p}.stl" for p in args.parts] or sorted((ROOT / "objects").glob("*.stl"))
    print(f"workers {args.workers}, load average {os.getloadavg()[0]:.2f} at start")
    head = (f"{'part':<14}{'grasps R (anti)':>16}{'grasps L (anti)':>16}{'poses':>6}{'reach R':>9}{'reach L':>9}"
            f"{'free pairs':>11}{'handovers':>10}{'rests':>6} | {'grasps s':>8}{'reach s':>8}{'pairs s':>8}{'total s':>8}")
    print(head)
    for path in paths:
        r = bench_part(path, robot, hands, params, args.workers)
        print(f"{r['part']:<14}{r['g_r']:>9} ({r['g_r_anti']:>4}){r['g_l']:>9} ({r['g_l_anti']:>4}){r['poses']:>6}"
              f"{r['reach_r']:>9}{r['reach_l']:>9}{r['free']:>11}{r['handovers']:>10}{r['rests_n']:>6} | "
              f"{r['grasps']:>8.2f}{r['reach']:>8.1f}{r['pairs']:>8.2f}{r['total']:>8.1f}", flush=True)
    print(f"load average {os.getloadavg()[0]:.2f} at end")


if __name__ == "__main__":
    main()

"""The manipulation graph on the posture-triple benchmark's start/goal set: auto and every forced strategy.

The 24 L-bracket queries of bench/pickplace.py (seed 0) in one warm process (databases,
robot, IK pool loaded): ``plan_manipulation`` under ``auto`` and under each forced
strategy, every plan run through `dualarm check`'s ``check_plan``. Reported per strategy:
plans found, plans failing the check, median and worst planning time (s, from the call to
the posture records; the plan's JSON assembly excluded).

Run: ``.venv/bin/python bench/graph.py`` (about 1 minute).
"""

from __future__ import annotations

import sys
from pathlib import Path

import numpy as np

sys.path.insert(0, str(Path(__file__).resolve().parent))

import pickplace as triple  # noqa: E402  (the same queries and scene)
from dualarm_cli.db.hdf5 import read_database  # noqa: E402
from dualarm_cli.io.robotfile import load_robot_spec  # noqa: E402
from dualarm_cli.io.scene import load_scene  # noqa: E402
from dualarm_cli.planning.graph import STRATEGIES, plan_manipulation  # noqa: E402
from dualarm_cli.planning.plan import ObjectRef  # noqa: E402
from dualarm_cli.planning.postures import PostureSearch  # noqa: E402
from dualarm_cli.robot.collision import scene_obstacles  # noqa: E402
from dualarm_cli.robot.model import load_robot  # noqa: E402
from dualarm_cli.robot.parallel import ParallelIK  # noqa: E402


def main() -> None:
    queries = triple.pairs(np.random.default_rng(0))
    spec = load_robot_spec("baxter")
    robot, db = load_robot(spec), read_database(triple.OBJECT_DB, "object", spec)
    scene = load_scene(triple.SCENE)
    part = ObjectRef(Path(str(db.attrs["mesh_path"])), float(db.attrs["mesh_scale"]), db.mesh.mass, db.mesh.com)
    print(f"manipulation graph, demo cell, {triple.PART}: {len(queries)} start/goal pairs of bench/pickplace.py, "
          "2 IK workers")
    with ParallelIK(spec) as ik:
        search = PostureSearch(robot, scene_obstacles(scene), db, ik)
        plan_manipulation(search, queries[0][1], queries[0][2])      # warm-up
        for strategy in STRATEGIES:
            times, chosen, invalid, failures = [], {}, 0, []
            for label, T_start, T_goal in queries:
                seconds, result, reason, report = triple.solve_and_check(search, spec, part, scene, T_start, T_goal,
                                                                         strategy)
                times.append(seconds)
                if result is None:
                    failures.append(f"{label}: {reason[:140]}")
                    continue
                chosen[result.strategy] = chosen.get(result.strategy, 0) + 1
                invalid += not report.ok
            found = sum(chosen.values())
            print(f"  {strategy:14s} solved {found:2d}/{len(queries)} ({100 * found / len(queries):3.0f} %), "
                  f"strategies {chosen}, failing check {invalid}, time median {np.median(times):.3f} s, "
                  f"worst {max(times):.3f} s")
            if strategy == "auto":
                for line in failures:
                    print(f"    {line}")


if __name__ == "__main__":
    main()

"""The manipulation graph: time to the first plan with 0, 1, 2 and 3 grasp changes, and how lazy the search is.

The 24 L-bracket queries of bench/pickplace.py (seed 0) in one warm process (databases,
robot, IK pool loaded; posture level, no motions): ``plan_manipulation`` under ``auto``
(plans with 0 or 1 grasp change, whatever is cheapest) and under forced sequences of 2 and 3
changes (``handover+place-regrasp``, ``place-regrasp+handover+place-regrasp``), every plan
run through `dualarm check`'s ``check_plan``. Reported per run: plans found by number of
grasp changes, plans failing the check, median and worst time to the first plan (s, the call
to ``plan_manipulation``), and the edges the lazy search evaluated (took from its queue and
checked) against the edges of the whole graph of the query (``ManipulationGraph.edge_count``).

Run: ``.venv/bin/python bench/graph.py`` (a few minutes).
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
from dualarm_cli.planning import graph as manipulation  # noqa: E402
from dualarm_cli.planning.plan import ObjectRef  # noqa: E402
from dualarm_cli.planning.postures import PostureSearch  # noqa: E402
from dualarm_cli.robot.collision import scene_obstacles  # noqa: E402
from dualarm_cli.robot.model import load_robot  # noqa: E402
from dualarm_cli.robot.parallel import ParallelIK  # noqa: E402

RUNS = ("auto", "handover+place-regrasp", "place-regrasp+handover+place-regrasp")


class Counting(manipulation.ManipulationGraph):
    """The graph of the library, remembered so the benchmark can read its counters after the search."""

    last = None

    def __init__(self, *args, **kwargs):
        super().__init__(*args, **kwargs)
        Counting.last = self


def changes(strategy: str) -> int:
    return 0 if strategy in ("right", "left", "both") else len(strategy.split("+"))


def main() -> None:
    queries = triple.pairs(np.random.default_rng(0))
    spec = load_robot_spec("baxter")
    robot, db = load_robot(spec), read_database(triple.OBJECT_DB, "object", spec)
    scene = load_scene(triple.SCENE)
    part = ObjectRef(Path(str(db.attrs["mesh_path"])), float(db.attrs["mesh_scale"]), db.mesh.mass, db.mesh.com)
    manipulation.ManipulationGraph = Counting
    print(f"manipulation graph, demo cell, {triple.PART}: {len(queries)} start/goal pairs of bench/pickplace.py, "
          "2 IK workers, posture level (no motions)")
    with ParallelIK(spec) as ik:
        search = PostureSearch(robot, scene_obstacles(scene), db, ik)
        manipulation.plan_manipulation(search, queries[0][1], queries[0][2])      # warm-up
        for strategy in RUNS:
            by_changes: dict[int, list[float]] = {}
            invalid, failed, ratios = 0, [], []
            for label, T_start, T_goal in queries:
                seconds, result, reason, report = triple.solve_and_check(search, spec, part, scene, T_start, T_goal,
                                                                         strategy)
                if result is None:
                    failed.append(f"{label}: {reason[:120]}")
                    continue
                by_changes.setdefault(changes(result.strategy), []).append(seconds)
                invalid += not report.ok
                graph = Counting.last
                ratios.append((graph.evaluated, graph.edge_count()))
            found = sum(len(v) for v in by_changes.values())
            print(f"  {strategy}: solved {found}/{len(queries)}, failing check {invalid}")
            for n, times in sorted(by_changes.items()):
                print(f"    {n} grasp change(s): {len(times):2d} plans, time to the first plan median "
                      f"{np.median(times):.3f} s, worst {max(times):.3f} s")
            if ratios:
                ev, total = np.array(ratios).T
                print(f"    edges evaluated: median {np.median(ev):.0f} of {np.median(total):.0f} in the whole graph "
                      f"(median share {100 * np.median(ev / total):.2f} %)")
            for line in failed[:3]:
                print(f"    no plan: {line}")


if __name__ == "__main__":
    main()

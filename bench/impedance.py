"""The same plans replayed at two contact impedances (issue 24; docs/simulate.md "Impedance").

bench/simulate.py's first ``--queries`` queries (the make-demo query, then bench/pickplace.py's pairs), each planned
once (``--strategy auto``, motions) and replayed nominally by ``simulate_plan`` twice in turn: with the robot
description's ``[simulate]`` impedance replaced by MuJoCo's default (0.9, 0.95), then by the branch's default
(0.99, 0.999); nothing else differs. Prints per plan and impedance the verdict, the final error, each hand's slip and
the worst tool tracking.

    nice .venv/bin/python bench/impedance.py [--queries 5]
"""

from __future__ import annotations

import argparse
import json
import sys
import tempfile
from dataclasses import replace
from pathlib import Path

import numpy as np

sys.path.insert(0, str(Path(__file__).resolve().parent))

import pickplace as triple  # noqa: E402  (the same queries and scene)
import dualarm_cli.simulate.settings as settings  # noqa: E402
from dualarm_cli.planning.pickplace import PickPlaceSession  # noqa: E402
from dualarm_cli.simulate import simulate_plan  # noqa: E402

IMPEDANCES = ((0.9, 0.95), (settings.SimParams().impedance_min, settings.SimParams().impedance_max))


def main() -> None:
    parser = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    parser.add_argument("--queries", type=int, default=5, help="how many queries (the demo's first)")
    args = parser.parse_args()
    triple.ensure_databases()
    queries = ([triple.demo_query()] + triple.pairs(np.random.default_rng(0)))[:args.queries]
    read = settings.load_sim_params
    with PickPlaceSession(triple.OBJECT_DB, triple.SCENE) as session, tempfile.TemporaryDirectory() as tmp:
        for index, (label, T_start, T_goal) in enumerate(queries):
            path = Path(tmp) / f"plan_{index}.json"
            path.write_text(json.dumps(session.plan(T_start, T_goal).to_json()))
            for low, high in IMPEDANCES:
                # simulate_plan reads the robot's [simulate] table through this function when it runs
                settings.load_sim_params = lambda robot, lo=low, hi=high: replace(read(robot), impedance_min=lo,
                                                                                  impedance_max=hi)
                report, _ = simulate_plan(path, triple.SCENE, runs=1)
                run = report["runs"][0]
                slip = ", ".join(f"{side} {v['mm']:.3f}" for side, v in run["slip"].items())
                final = run["final_error"]
                print(f"{index:2d} {label} solimp {low}-{high}: {report['status']}, final {final['mm']:.3f} mm "
                      f"{final['deg']:.3f} deg; slip mm {slip or '-'}; tracking "
                      f"{max(v['mm'] for v in run['tracking'].values()):.3f} mm", flush=True)
    settings.load_sim_params = read


if __name__ == "__main__":
    main()

"""`dualarm simulate` over the demo cell's plans: pass/fail, final error, wall time per simulated second.

The make-demo query (from (0.7, -0.7) on the table into the tray, the placement `plan-place` gives first) and
the 24 L-bracket start/goal pairs of bench/pickplace.py (seed 0), planned with motions (`--strategy auto`) on
one :class:`PickPlaceSession`, each plan written to a temporary file and replayed by ``simulate_plan`` (as
`dualarm simulate PLAN --scene scenes/demo.toml --seeds N` does) in this process.

Run: ``nice .venv/bin/python bench/simulate.py [--queries N] [--first K] [--seeds N]`` (about 40 s of wall time a plan
and a run on a loaded 2-core machine).
"""

from __future__ import annotations

import argparse
import json
import os
import sys
import tempfile
import time
from pathlib import Path

import numpy as np

sys.path.insert(0, str(Path(__file__).resolve().parent))

import pickplace as triple  # noqa: E402  (the same queries and scene)
from dualarm_cli.errors import NoSolution  # noqa: E402
from dualarm_cli.planning.pickplace import PickPlaceSession  # noqa: E402
from dualarm_cli.simulate import simulate_plan  # noqa: E402


def main() -> None:
    parser = argparse.ArgumentParser()
    parser.add_argument("--queries", type=int, default=25, help="how many queries (the demo's first)")
    parser.add_argument("--first", type=int, default=0, help="skip the queries before this index")
    parser.add_argument("--seeds", type=int, default=1, help="runs per plan (dualarm simulate --seeds)")
    args = parser.parse_args()
    triple.ensure_databases()
    queries = ([triple.demo_query()] + triple.pairs(np.random.default_rng(0)))[:args.queries]
    rows = []
    print(f"load average {os.getloadavg()[0]:.2f}", flush=True)
    with PickPlaceSession(triple.OBJECT_DB, triple.SCENE) as session, tempfile.TemporaryDirectory() as tmp:
        for index, (label, T_start, T_goal) in enumerate(queries):
            if index < args.first:
                continue
            try:
                plan = session.plan(T_start, T_goal).to_json()
            except NoSolution as exc:
                print(f"{index:2d} {label}: no plan ({exc.reason[:80]})", flush=True)
                continue
            path = Path(tmp) / f"plan_{index}.json"
            path.write_text(json.dumps(plan))
            started = time.perf_counter()
            report, _ = simulate_plan(path, triple.SCENE, runs=args.seeds)
            wall = time.perf_counter() - started
            simulated = report["model"]["reference"]["duration"] * args.seeds
            worst = next(r for r in report["runs"] if r["name"] == report["worst"])
            rows.append((report["status"] == "pass", wall / simulated))
            print(f"{index:2d} {label} ({plan['strategy']}): {report['status']}, worst run {worst['name']}: "
                  f"{worst['final_error']['mm']:.2f} mm {worst['final_error']['deg']:.2f} deg; "
                  f"{simulated:.1f} s simulated in {wall:.1f} s ({wall / simulated:.2f} s/s, load "
                  f"{os.getloadavg()[0]:.2f}); {report['reason'] or ''}", flush=True)
    passed = sum(ok for ok, _ in rows)
    print(f"passed {passed} of {len(rows)} plans; wall per simulated second median "
          f"{np.median([r for _, r in rows]):.2f} s")


if __name__ == "__main__":
    main()

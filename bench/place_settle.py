"""plan-place answers released in MuJoCo: how many stay (centre of mass under 2 mm, turn under 2 deg in 1 s).

The queries of tests/test_place_settle.py (12 shipped part / fixture pairs, --top 5) and the 4 x 4 x 14 cm
carton near the bottom of the shipped V-groove (--top 50), each answer released at rest at its pose with
``dualarm simulate``'s set-up without the robot (dualarm_cli/simulate/rest.py). Prints per query the answers, how
many moved past the bound, and the largest motion; then the seconds of planning and of physics.

    PYTHONPATH=. .venv/bin/python bench/place_settle.py
"""

from __future__ import annotations

import sys
import tempfile
import time
from pathlib import Path

import numpy as np
import trimesh

ROOT = Path(__file__).resolve().parents[1]
sys.path.insert(0, str(ROOT))
sys.path.insert(0, str(ROOT / "tests"))

from dualarm_cli.placement.planner import NoSolution, plan_place  # noqa: E402
from test_place_settle import CASES, DEG, MM, fixture_db, part_db, placement_db, released  # noqa: E402


def main() -> None:
    with tempfile.TemporaryDirectory() as tmp:
        carton = Path(tmp) / "carton.stl"
        trimesh.creation.box([0.04, 0.04, 0.14]).export(carton)
        queries = [(f, p, part_db(p), pt, top) for f, p, pt, top in CASES]
        queries.append(("v_groove", "carton", placement_db(carton), (0.0, 0.0, 0.021), 50))
        print(f"{'fixture':<12}{'part':<11}{'answers':>8}{'moved':>7}{'worst mm':>10}{'worst deg':>10}"
              f"{'plan s':>8}{'physics s':>10}")
        total, moved_total = 0, 0
        for fixture, part, obj, point, top in queries:
            env = fixture_db(fixture)
            start = time.perf_counter()
            try:
                result = plan_place(obj, env, np.eye(4), np.array(point), top=top, radius=0.1)
            except NoSolution:
                print(f"{fixture:<12}{part:<11}{'none':>8}")
                continue
            planned = time.perf_counter() - start
            motion = np.array(released(obj, env, result.placements))
            physics = time.perf_counter() - start - planned
            moved = int(np.sum((motion[:, 0] > MM) | (motion[:, 1] > DEG)))
            total, moved_total = total + len(motion), moved_total + moved
            print(f"{fixture:<12}{part:<11}{len(motion):>8}{moved:>7}{motion[:, 0].max():>10.2f}"
                  f"{motion[:, 1].max():>10.2f}{planned:>8.2f}{physics:>10.2f}", flush=True)
        print(f"\n{moved_total} of {total} answers moved past {MM:g} mm or {DEG:g} deg")


if __name__ == "__main__":
    main()

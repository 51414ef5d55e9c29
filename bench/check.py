"""Time `dualarm check` on plans with a motion: the whole command, and the sweep per configuration.

The plan is tests/check_motion_plan.py's hand-built one (pick and place of a box by the right
hand: eight segments, about 410 swept configurations); ``databases/demo_plan.json`` is timed
too when `make demo` has written it. The whole command is a fresh process (Python start and
imports included), median of RUNS; CPU time is the child's user + system time.

    .venv/bin/python bench/check.py
"""

from __future__ import annotations

import json
import os
import resource
import statistics
import subprocess
import sys
import tempfile
import time
from pathlib import Path

ROOT = Path(__file__).resolve().parents[1]
sys.path.insert(0, str(ROOT))
sys.path.insert(0, str(ROOT / "tests"))

from check_motion_plan import MotionPlan, description_with_accelerations  # noqa: E402
from dualarm_cli.check import check_plan  # noqa: E402

RUNS = 3


def command(plan: Path) -> tuple[float, float, str]:
    """Median wall-clock and CPU seconds of `dualarm check PLAN`, and its status."""
    walls, cpus, status = [], [], ""
    for _ in range(RUNS):
        before = resource.getrusage(resource.RUSAGE_CHILDREN)
        started = time.perf_counter()
        r = subprocess.run([sys.executable, "-m", "dualarm_cli", "check", str(plan)], capture_output=True, text=True,
                           cwd=ROOT)
        walls.append(time.perf_counter() - started)
        after = resource.getrusage(resource.RUSAGE_CHILDREN)
        cpus.append(after.ru_utime - before.ru_utime + after.ru_stime - before.ru_stime)
        status = json.loads(r.stdout)["status"] if r.stdout else r.stderr.strip()
    return statistics.median(walls), statistics.median(cpus), status


def main() -> None:
    print(f"load average {os.getloadavg()[0]:.1f}")
    with tempfile.TemporaryDirectory() as folder:
        folder = Path(folder)
        made = MotionPlan(folder, description_with_accelerations(folder))
        plans = [("hand-built box plan (8 segments)", made.json)]
        demo = ROOT / "databases" / "demo_plan.json"
        if demo.is_file():
            plans.append(("databases/demo_plan.json", json.loads(demo.read_text())))
        for name, plan in plans:
            path = folder / "plan.json"
            path.write_text(json.dumps(plan))
            started = time.process_time()
            report = check_plan(plan)
            cpu = time.process_time() - started
            swept = next((n for n in report.notes if "swept at" in n), "no motion")
            wall, child_cpu, status = command(path)
            print(f"{name}: {status}; {swept}; check_plan {cpu:.2f} s CPU in this process; "
                  f"`dualarm check` {wall:.2f} s wall, {child_cpu:.2f} s CPU (median of {RUNS})")


if __name__ == "__main__":
    main()

"""Time `dualarm show` on a three-step Baxter plan: the whole command, then where the time goes.

The plan is tests/render_plan.py's hand-built one (pick, handover, place on the demo
cell); ``databases/demo_plan.json`` is timed too when `make demo` has written it. The
whole command is a fresh process each run (Python start and imports included), median
of RUNS; the breakdown is one run in this process.

    .venv/bin/python bench/render.py
"""

from __future__ import annotations

import os
import statistics
import subprocess
import sys
import tempfile
import time
from pathlib import Path

ROOT = Path(__file__).resolve().parents[1]
sys.path.insert(0, str(ROOT))
sys.path.insert(0, str(ROOT / "tests"))

from dualarm_cli.params import RenderParams  # noqa: E402
from dualarm_cli.render import show  # noqa: E402
from dualarm_cli.render.draw import render_png  # noqa: E402
from dualarm_cli.render.glb import write_glb  # noqa: E402
from dualarm_cli.planning.plan import read_plan_file  # noqa: E402
from dualarm_cli.render.robot_meshes import RobotMeshes  # noqa: E402
from render_plan import hand_built_plan  # noqa: E402

RUNS = 3
WIDTH, HEIGHT = 1600, 900


def command_seconds(plan: Path, out: Path, geometry: str) -> list[float]:
    times = []
    for _ in range(RUNS):
        started = time.perf_counter()
        subprocess.run([sys.executable, "-m", "dualarm_cli", "show", str(plan), "--out", str(out / "plan.png"),
                        "--glb", str(out / "plan.glb"), "--robot-geometry", geometry,
                        "--width", str(WIDTH), "--height", str(HEIGHT)], check=True, capture_output=True, cwd=ROOT)
        times.append(time.perf_counter() - started)
    return times


def breakdown(plan_path: Path, out: Path, geometry: str) -> dict[str, float]:
    marks = {}
    started = time.perf_counter()
    plan = read_plan_file(plan_path)
    RobotMeshes(plan.robot.urdf, plan.robot.package_dirs, geometry)
    marks["load robot meshes"] = time.perf_counter() - started
    started = time.perf_counter()
    picture = show.plan_file_picture(plan_path, geometry)
    marks["whole picture (reloads the robot)"] = time.perf_counter() - started
    started = time.perf_counter()
    render_png(picture, out / "plan.png", WIDTH, HEIGHT, RenderParams())
    marks["PNG (rasterize 3 panels, compose, save)"] = time.perf_counter() - started
    started = time.perf_counter()
    write_glb(picture, out / "plan.glb")
    marks["GLB"] = time.perf_counter() - started
    marks["triangles per panel"] = sum(len(p.faces) for p in picture.panels[0].parts)
    return marks


def main() -> None:
    print(f"load average {os.getloadavg()[0]:.2f} (2 cores, shared); {WIDTH} x {HEIGHT} px, PNG and GLB")
    with tempfile.TemporaryDirectory() as tmp:
        tmp = Path(tmp)
        plans = [("hand-built 3-step Baxter plan", hand_built_plan(tmp / "plan.json"))]
        demo = ROOT / "databases" / "demo_plan.json"
        if demo.is_file():
            plans.append((f"databases/demo_plan.json ({len(read_plan_file(demo).steps)} steps)", demo))
        for label, plan in plans:
            for geometry in ("collision", "visual"):
                times = command_seconds(plan, tmp, geometry)
                print(f"{label}, {geometry} geometry: `dualarm show` {statistics.median(times):.2f} s "
                      f"(median of {RUNS}; {', '.join(f'{t:.2f}' for t in times)})")
        for geometry in ("collision", "visual"):
            print(f"breakdown, {geometry}: " + "; ".join(
                f"{k} {v:.2f} s" if isinstance(v, float) else f"{k} {v}"
                for k, v in breakdown(plans[0][1], tmp, geometry).items()))


if __name__ == "__main__":
    main()

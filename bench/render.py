"""Time `dualarm show` on a three-step Baxter plan: the whole command, then where the time goes;
then a plan's motion: `--filmstrip 8` and the animated GLB.

The plan is tests/render_plan.py's hand-built one (pick, handover, place on the demo
cell); ``databases/demo_plan.json`` is timed too when `make demo` has written it. The
whole command is a fresh process each run (Python start and imports included), median
of RUNS; the breakdown is one run in this process. The motion is the demo plan's own
when it has one, else (or without the demo plan: the hand-built plan's) a stand-in from
tests/motion_plan.py: straight joint-space lines between the steps, MOTION_ROWS rows a
segment every 0.05 s (a 20 s motion, 397 keyframes: about what TOPP-RA's rows of a
whole plan come to).

    .venv/bin/python bench/render.py [--motion-only]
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

from dualarm_cli.params import RenderParams  # noqa: E402
from dualarm_cli.render import show  # noqa: E402
from dualarm_cli.render.draw import render_png  # noqa: E402
from dualarm_cli.render.glb import write_glb  # noqa: E402
from dualarm_cli.contract.plan import read_plan_file  # noqa: E402
from dualarm_cli.render.robot_meshes import RobotMeshes  # noqa: E402
from motion_plan import with_interpolated_motion  # noqa: E402
from render_plan import hand_built_plan  # noqa: E402

RUNS = 3
WIDTH, HEIGHT = 1600, 900
MOTION_ROWS = 100
FILMSTRIP = 8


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
    picture = show.PlanFile(plan_path, geometry).still()
    marks["whole picture (reloads the robot)"] = time.perf_counter() - started
    started = time.perf_counter()
    render_png(picture, out / "plan.png", WIDTH, HEIGHT, RenderParams())
    marks["PNG (rasterize 3 panels, compose, save)"] = time.perf_counter() - started
    started = time.perf_counter()
    write_glb(picture, out / "plan.glb")
    marks["GLB"] = time.perf_counter() - started
    marks["triangles per panel"] = sum(len(p.faces) for p in picture.panels[0].parts)
    return marks


def motion_seconds(plan: Path, geometry: str, *flags: str) -> tuple[list[float], list[float]]:
    """Wall and CPU (user + system) times of `dualarm show PLAN --robot-geometry G FLAGS` (fresh processes):
    on a shared machine the CPU time is the figure a quiet one would show as wall time."""
    walls, cpus = [], []
    for _ in range(RUNS):
        before = resource.getrusage(resource.RUSAGE_CHILDREN)
        started = time.perf_counter()
        subprocess.run([sys.executable, "-m", "dualarm_cli", "show", str(plan), "--robot-geometry", geometry, *flags],
                       check=True, capture_output=True, cwd=ROOT)
        walls.append(time.perf_counter() - started)
        after = resource.getrusage(resource.RUSAGE_CHILDREN)
        cpus.append(after.ru_utime - before.ru_utime + after.ru_stime - before.ru_stime)
    return walls, cpus


def motion_plan(plans: list[tuple[str, Path]], tmp: Path) -> tuple[str, Path]:
    """The last of ``plans`` (the demo plan when there is one) with a motion: its own or a stand-in."""
    label, plan = plans[-1]
    if "motion" in json.loads(plan.read_text()):
        return f"{label}, its own motion", plan
    return (f"{label} + interpolated stand-in motion ({MOTION_ROWS} rows a segment)",
            with_interpolated_motion(plan, tmp / "motion.json", rows=MOTION_ROWS))


def main() -> None:
    print(f"load average {os.getloadavg()[0]:.2f} (2 cores, shared); {WIDTH} x {HEIGHT} px, PNG and GLB")
    with tempfile.TemporaryDirectory() as tmp:
        tmp = Path(tmp)
        plans = [("hand-built 3-step Baxter plan", hand_built_plan(tmp / "plan.json"))]
        demo = ROOT / "databases" / "demo_plan.json"
        if demo.is_file():
            plans.append((f"databases/demo_plan.json ({len(read_plan_file(demo).steps)} steps)", demo))
        for label, plan in plans if "--motion-only" not in sys.argv else ():
            for geometry in ("collision", "visual"):
                times = command_seconds(plan, tmp, geometry)
                print(f"{label}, {geometry} geometry: `dualarm show` {statistics.median(times):.2f} s "
                      f"(median of {RUNS}; {', '.join(f'{t:.2f}' for t in times)})")
        label, plan = motion_plan(plans, tmp)
        posed = show.PlanFile(plan).motion
        keyframe_times, _, _ = posed.keyframes()
        print(f"motion: {label}: {len(posed.motion.segments)} segments, {len(keyframe_times)} keyframes, "
              f"{keyframe_times[-1] - keyframe_times[0]:.1f} s")
        for geometry in ("collision", "visual"):
            for what, flags in ((f"--filmstrip {FILMSTRIP} --out film.png", ("--filmstrip", str(FILMSTRIP), "--out",
                                                                             str(tmp / "film.png"))),
                                ("--glb plan.glb (animated)", ("--glb", str(tmp / "motion.glb")))):
                walls, cpus = motion_seconds(plan, geometry, *flags, "--width", str(WIDTH), "--height", str(HEIGHT))
                print(f"{geometry} geometry: `dualarm show PLAN {what}` {statistics.median(walls):.2f} s wall "
                      f"(median of {RUNS}; {', '.join(f'{t:.2f}' for t in walls)}), "
                      f"{statistics.median(cpus):.2f} s CPU")
        started = time.perf_counter()
        picture = posed.animated("motion")
        marks = {"animation tracks (FK of every keyframe)": time.perf_counter() - started}
        started = time.perf_counter()
        write_glb(picture, tmp / "motion.glb")
        marks["animated GLB written"] = time.perf_counter() - started
        started = time.perf_counter()
        film = posed.filmstrip("film", FILMSTRIP)
        marks[f"{FILMSTRIP} frames posed"] = time.perf_counter() - started
        started = time.perf_counter()
        render_png(film, tmp / "film.png", WIDTH, HEIGHT, RenderParams())
        marks[f"filmstrip PNG ({FILMSTRIP} panels rasterized)"] = time.perf_counter() - started
        print("breakdown, motion, collision: " + "; ".join(f"{k} {v:.2f} s" for k, v in marks.items()))
        for geometry in ("collision", "visual") if "--motion-only" not in sys.argv else ():
            print(f"breakdown, {geometry}: " + "; ".join(
                f"{k} {v:.2f} s" if isinstance(v, float) else f"{k} {v}"
                for k, v in breakdown(plans[0][1], tmp, geometry).items()))


if __name__ == "__main__":
    main()

"""Grasps along the pad: pick success on lying cylinders per hand, and the build time of a 327,680-face part.

    .venv/bin/python bench/pad_depths.py [--workers N] [--skip-sphere]

Pick success: cylinders of 2, 3 and 4 cm diameter (6 cm long, 32 facets) lie on the demo
table (scenes/demo.toml) 0.2 mm above its top, axis along x or y, at 6 positions both
arms reach (12 start poses); a hand picks where at least one of its grasps has a
collision-free IK solution at the start (PostureSearch.survivors). Each cylinder is built
twice with the default parameters: with contacts at the pad centre only (pad_depths = 1,
the earlier behaviour) and along the pad (the default pad_depths). Spheres: `dualarm
build-db` of icospheres of 327,680 faces (issue 15's parts): 6 cm (wider than both hands, no
grasps) and 4 cm (graspable); wall and CPU time of the command (user + system of the child),
the load average, and the grasps per hand.
"""

from __future__ import annotations

import argparse
import json
import os
import resource
import subprocess
import sys
import tempfile
import time
from dataclasses import replace
from pathlib import Path

import numpy as np
import trimesh

ROOT = Path(__file__).resolve().parents[1]
sys.path.insert(0, str(ROOT))

from dualarm_cli.builder import BuildParams, build_object_database  # noqa: E402
from dualarm_cli.db.hdf5 import write_database, read_database  # noqa: E402
from dualarm_cli.io.meshes import load_mesh  # noqa: E402
from dualarm_cli.io.robotfile import SIDES, load_robot_spec  # noqa: E402
from dualarm_cli.io.scene import load_scene  # noqa: E402
from dualarm_cli.planning.graph.postures import PostureSearch  # noqa: E402
from dualarm_cli.robot.collision import scene_obstacles  # noqa: E402
from dualarm_cli.robot.model import load_robot  # noqa: E402
from dualarm_cli.robot.parallel import ParallelIK  # noqa: E402

TABLE_TOP, GAP = -0.18, 0.0002
POSITIONS = [(0.45, 0.0), (0.45, 0.15), (0.45, -0.15), (0.5, 0.2), (0.75, 0.2), (0.72, -0.12)]


def starts(radius: float) -> list[np.ndarray]:
    out = []
    for x, y in POSITIONS:
        for yaw in (0.0, np.pi / 2):
            T = trimesh.transformations.rotation_matrix(yaw, [0, 0, 1])
            T[:3, 3] = [x, y, TABLE_TOP + radius + GAP]
            out.append(T)
    return out


def main() -> None:
    parser = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    parser.add_argument("--workers", type=int, default=os.cpu_count() or 1)
    parser.add_argument("--skip-sphere", action="store_true", help="leave out the 327,680-face builds")
    args = parser.parse_args()
    print(f"workers {args.workers}, load average {os.getloadavg()[0]:.2f} at start")
    spec = load_robot_spec("baxter")
    scene = load_scene(ROOT / "scenes" / "demo.toml")
    robot = load_robot(spec)
    obstacles = scene_obstacles(scene)
    tmp = Path(tempfile.mkdtemp(prefix="pad_depths_"))
    print(f"{'cylinder':<10}{'pad_depths':>11}{'right picks':>13}{'left picks':>12}{'build s':>9}")
    with ParallelIK(spec, args.workers) as ik:
        for diameter in (0.02, 0.03, 0.04):
            mesh = trimesh.creation.cylinder(radius=diameter / 2, height=0.06, sections=32)
            mesh.apply_transform(trimesh.transformations.rotation_matrix(np.pi / 2, [0, 1, 0]))
            stl = tmp / f"cyl{int(diameter * 1000)}.stl"
            mesh.export(stl)
            data = load_mesh(stl, solid=True)
            for depths in (1, BuildParams().grasp.pad_depths):
                params = BuildParams(workers=args.workers)
                params = replace(params, grasp=replace(params.grasp, pad_depths=depths))
                t0 = time.perf_counter()
                db_path = write_database(tmp / f"{stl.stem}_{depths}.h5", build_object_database(data, spec, None, params))
                built = time.perf_counter() - t0
                db = read_database(db_path, "object", robot=spec)
                search = PostureSearch(robot, obstacles, db, ik)
                picks = {side: 0 for side in SIDES}
                for T in starts(diameter / 2):
                    postures = search.query(T, T)
                    for side in SIDES:
                        picks[side] += int(len(postures.survivors(side, postures.start).grasp) > 0)
                n = len(POSITIONS) * 2
                print(f"{diameter * 100:>4.0f} cm{depths:>15}{picks['right']:>9} / {n}{picks['left']:>8} / {n}{built:>9.1f}",
                      flush=True)
    if not args.skip_sphere:
        for diameter in (0.06, 0.04):
            sphere = tmp / f"sphere{int(diameter * 100)}cm.stl"
            trimesh.creation.icosphere(subdivisions=7, radius=diameter / 2).export(sphere)
            before = resource.getrusage(resource.RUSAGE_CHILDREN)
            t0 = time.perf_counter()
            r = subprocess.run([sys.executable, "-m", "dualarm_cli", "build-db", "--object", sphere, "--out",
                                tmp / "sphere.h5", "--workers", str(args.workers)], capture_output=True, text=True)
            wall = time.perf_counter() - t0
            after = resource.getrusage(resource.RUSAGE_CHILDREN)
            cpu = after.ru_utime - before.ru_utime + after.ru_stime - before.ru_stime
            out = json.loads(r.stdout) if r.returncode == 0 else {}
            print(f"build-db, {diameter * 100:.0f} cm sphere of 327,680 faces: {wall:.1f} s wall, {cpu:.1f} s CPU, "
                  f"load {os.getloadavg()[0]:.1f} (exit {r.returncode}); grasps right {out.get('grasps_right')}, "
                  f"left {out.get('grasps_left')}", flush=True)

if __name__ == "__main__":
    main()

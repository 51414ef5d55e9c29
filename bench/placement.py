"""Time plan_place per query, after loading, on every fixture, and count what each test pruned.

The databases are built in memory first (not timed); a query is everything
``dualarm plan-place`` does after reading them: patches, FCL BVHs, candidate poses,
the three tests, ranking. Median of a few runs after one warm-up. The last two rows
use meshes subdivided (x4 faces per step, planes kept) to the aimed sizes: objects up
to ~5,000 faces, environments ~20,000+.

    .venv/bin/python bench/placement.py
"""

from __future__ import annotations

import statistics
import sys
import tempfile
import time
from dataclasses import replace
from pathlib import Path

import numpy as np
import trimesh

ROOT = Path(__file__).resolve().parents[1]
sys.path.insert(0, str(ROOT))

from dualarm_cli.builder import build_environment_database, build_object_database  # noqa: E402
from dualarm_cli.io.meshes import load_mesh  # noqa: E402
from dualarm_cli.io.robotfile import load_robot_spec  # noqa: E402
from dualarm_cli.params import PlaceParams  # noqa: E402
from dualarm_cli.placement.planner import plan_place  # noqa: E402

OBJECTS = ROOT / "objects"
RUNS = 5

# (fixture, part, point in the fixture's frame, friction, subdivisions of part, of fixture)
CASES = [
    ("table", "l_bracket", (0.0, 0.0, 0.0), 0.5, 0, 0),
    ("tray", "bar", (0.03, 0.02, 0.01), 0.5, 0, 0),
    ("v_groove", "hex_prism", (0.0, 0.0, 0.02), 0.5, 0, 0),
    ("v_groove", "square_bar", (0.0, 0.0, 0.02), 0.0, 0, 0),
    ("slot_holder", "bar", (0.0, 0.0, 0.01), 0.5, 0, 0),
    ("shelf", "bar", (0.077, 0.0, 0.1), 0.5, 0, 0),
    ("cup_holder", "peg", (0.0, 0.0, 0.01), 0.5, 0, 0),
    ("v_groove", "hex_prism", (0.0, 0.0, 0.02), 0.5, 4, 5),
    ("tray", "l_bracket", (0.03, 0.02, 0.01), 0.5, 4, 4),
]


def mesh_file(path: Path, subdivisions: int, folder: Path) -> Path:
    """``path`` itself, or a copy subdivided ``subdivisions`` times (same surface, 4x faces each)."""
    if subdivisions == 0:
        return path
    mesh = trimesh.load(str(path), force="mesh")
    vertices, faces = mesh.vertices, mesh.faces
    for _ in range(subdivisions):
        vertices, faces = trimesh.remesh.subdivide(vertices, faces)
    out = folder / f"{path.stem}_x{4 ** subdivisions}.stl"
    trimesh.Trimesh(vertices, faces).export(str(out))
    return out


def main() -> None:
    spec = load_robot_spec("baxter")
    header = (f"{'fixture':<12}{'part':<11}{'F_obj':>6}{'F_env':>7}{'mu':>5}{'ms/query':>10}"
              f"{'pairs':>7}{'convex':>7}{'cand':>7}{'penetr':>7}{'nocont':>7}{'unstab':>7}{'dupl':>6}"
              f"{'acc':>5}{'left':>7}")
    print(header)
    with tempfile.TemporaryDirectory() as tmp:
        for fixture, part, point, mu, sub_part, sub_env in CASES:
            obj = build_object_database(load_mesh(mesh_file(OBJECTS / f"{part}.stl", sub_part, Path(tmp))), spec)
            env = build_environment_database(load_mesh(mesh_file(OBJECTS / "fixtures" / f"{fixture}.stl", sub_env,
                                                                 Path(tmp)), max_extent=10.0))
            params = replace(PlaceParams(), friction=mu)
            query = np.array(point)
            result = plan_place(obj, env, np.eye(4), query, top=5, params=params)
            times = []
            for _ in range(RUNS):
                start = time.perf_counter()
                plan_place(obj, env, np.eye(4), query, top=5, params=params)
                times.append(time.perf_counter() - start)
            c = result.counts
            print(f"{fixture:<12}{part:<11}{len(obj.mesh.faces):>6}{len(env.mesh.faces):>7}{mu:>5.1f}"
                  f"{1000 * statistics.median(times):>10.1f}{c.pairs:>7}{c.convexity_pruned:>7}{c.candidates:>7}"
                  f"{c.penetration:>7}{c.no_contact:>7}{c.unstable:>7}{c.duplicates:>6}{c.accepted:>5}"
                  f"{c.unevaluated:>7}")


if __name__ == "__main__":
    main()

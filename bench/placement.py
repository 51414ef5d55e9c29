"""Time plan_place per query, after loading, on every fixture, and count what each test pruned.

The databases are built in memory first (not timed); a query is everything
``dualarm plan-place`` does after reading them: patches, coal BVHs, candidate poses,
the three tests (the contact model of geometry/contact.py), ranking. Median of a few
runs after one warm-up. The last row is truly curved and large: a scanned-like noisy
ellipsoid of 5,120 faces on a curved fixture of 20,480 faces (an oblate sphere, top
radius of curvature 2.5 m).

Then the settle share: every placement plan-place accepts on a table for the curved test
parts of tests/test_curved_placement.py (top 500, one rotation and position per pair),
judged by that test's settle check (the vertices within 0.1 mm of the table surround the
centre of mass), written independently of the planner.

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
from dualarm_cli.params import ContactParams, PlaceParams  # noqa: E402
from dualarm_cli.placement.planner import plan_place  # noqa: E402
sys.path.insert(0, str(ROOT / "tests"))
from test_curved_placement import SMALL, curved_meshes, settles  # noqa: E402

OBJECTS = ROOT / "objects"
RUNS = 3

# (fixture, part, point in the fixture's frame, friction, subdivisions of part, of fixture)
CASES = [
    ("table", "l_bracket", (0.0, 0.0, 0.0), 0.5, 0, 0),
    ("tray", "bar", (0.03, 0.02, 0.01), 0.5, 0, 0),
    ("v_groove", "hex_prism", (0.0, 0.0, 0.02), 0.5, 0, 0),
    ("v_groove", "square_bar", (0.0, 0.0, 0.02), 0.0, 0, 0),
    ("slot_holder", "bar", (0.0, 0.0, 0.01), 0.5, 0, 0),
    ("shelf", "bar", (0.077, 0.0, 0.1), 0.5, 0, 0),
    ("cup_holder", "peg", (0.0, 0.0, 0.01), 0.5, 0, 0),
    ("dome", "noisy_ellipsoid", (0.0, 0.0, 0.1), 0.5, 0, 0),
]


def curved_large(folder: Path) -> tuple[Path, Path]:
    """The scanned-like part (5,120 faces, 0.1 mm radial noise) and the curved fixture (20,480 faces)."""
    rng = np.random.default_rng(3)
    part = trimesh.creation.icosphere(subdivisions=4, radius=1.0)
    part.apply_scale([0.03, 0.02, 0.015])
    part.vertices += part.vertex_normals * rng.uniform(-1e-4, 1e-4, (len(part.vertices), 1))
    dome = trimesh.creation.icosphere(subdivisions=5, radius=0.5)
    dome.apply_scale([1.0, 1.0, 0.2])
    paths = folder / "noisy_ellipsoid.stl", folder / "dome.stl"
    part.export(paths[0])
    dome.export(paths[1])
    return paths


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
        part_path, dome_path = curved_large(Path(tmp))
        for fixture, part, point, mu, sub_part, sub_env in CASES:
            part_file = part_path if part == "noisy_ellipsoid" else mesh_file(OBJECTS / f"{part}.stl", sub_part, Path(tmp))
            env_file = dome_path if fixture == "dome" else mesh_file(OBJECTS / "fixtures" / f"{fixture}.stl", sub_env,
                                                                    Path(tmp))
            obj = build_object_database(load_mesh(part_file), spec, params=SMALL)
            env = build_environment_database(load_mesh(env_file, max_extent=10.0))
            params = replace(PlaceParams(), contact=ContactParams(friction=mu))
            query = np.array(point)
            radius = 0.01 if fixture == "dome" else 0.1
            result = plan_place(obj, env, np.eye(4), query, top=5, radius=radius, params=params)
            times = []
            for _ in range(RUNS):
                start = time.perf_counter()
                plan_place(obj, env, np.eye(4), query, top=5, radius=radius, params=params)
                times.append(time.perf_counter() - start)
            c = result.counts
            print(f"{fixture:<12}{part:<11}{len(obj.mesh.faces):>6}{len(env.mesh.faces):>7}{mu:>5.1f}"
                  f"{1000 * statistics.median(times):>10.1f}{c.pairs:>7}{c.convexity_pruned:>7}{c.candidates:>7}"
                  f"{c.penetration:>7}{c.no_contact:>7}{c.unstable:>7}{c.duplicates:>6}{c.accepted:>5}"
                  f"{c.unevaluated:>7}", flush=True)
        settle_share(spec, Path(tmp))


def settle_share(spec, folder: Path) -> None:
    """The share of accepted table placements of the curved test parts that pass the settle check."""
    table = build_environment_database(load_mesh(OBJECTS / "fixtures" / "table.stl", max_extent=10.0))
    top = float(table.mesh.vertices[:, 2].max())
    params = replace(PlaceParams(), rotations=1, positions=1, merge_symmetric=False)
    print(f"\n{'curved part':<14}{'faces':>6}{'accepted':>9}{'settle':>8}{'share':>8}{'s/query':>9}")
    for name, mesh in curved_meshes().items():
        path = folder / f"{name}.stl"
        mesh.export(path)
        obj = build_object_database(load_mesh(path), spec, params=SMALL)
        start = time.perf_counter()
        result = plan_place(obj, table, np.eye(4), np.array([0.0, 0.0, top]), top=500, radius=0.05, params=params)
        seconds = time.perf_counter() - start
        ok = sum(settles(p.T_world_object, obj.mesh.vertices, obj.mesh.com, top) for p in result.placements)
        n = len(result.placements)
        print(f"{name:<14}{len(obj.mesh.faces):>6}{n:>9}{ok:>8}{100.0 * ok / n:>7.1f}%{seconds:>9.2f}", flush=True)


if __name__ == "__main__":
    main()

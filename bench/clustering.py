"""Time cluster_mesh on the shipped parts and fixtures and on a 102,400-face mesh.

Baseline in the same run: trimesh's ``mesh.facets`` (coplanar face groups) on a fresh
mesh, so its adjacency caches start empty as ours do. Best of a few runs each.

    .venv/bin/python bench/clustering.py
"""

from __future__ import annotations

import os
import sys
import time
from pathlib import Path

import numpy as np
import trimesh

ROOT = Path(__file__).resolve().parents[1]
sys.path.insert(0, str(ROOT))

from dualarm_cli.geometry.clusters import cluster_mesh  # noqa: E402
from dualarm_cli.io.meshes import load_mesh  # noqa: E402
from dualarm_cli.params import ClusterParams  # noqa: E402


def perturbed_cylinder(sections: int = 400, subdivisions: int = 3, noise: float = 1e-6,
                       seed: int = 0) -> tuple[np.ndarray, np.ndarray]:
    """A cylinder (r 3 cm, h 8 cm, ``sections`` facets) subdivided ``subdivisions`` times
    (x4 faces each), every vertex moved by N(0, ``noise``) m: planar caps, a curved side."""
    mesh = trimesh.creation.cylinder(radius=0.03, height=0.08, sections=sections)
    vertices, faces = mesh.vertices, mesh.faces
    for _ in range(subdivisions):
        vertices, faces = trimesh.remesh.subdivide(vertices, faces)
    return vertices + np.random.default_rng(seed).normal(scale=noise, size=vertices.shape), faces


def best_ms(fn, runs: int) -> float:
    best = np.inf
    for _ in range(runs):
        start = time.perf_counter()
        fn()
        best = min(best, time.perf_counter() - start)
    return 1e3 * best


def main() -> None:
    meshes = []
    for path in sorted((ROOT / "objects").glob("*.stl")) + sorted((ROOT / "objects" / "fixtures").glob("*.stl")):
        kind = "environment" if path.parent.name == "fixtures" else "object"
        mesh = load_mesh(path, max_extent=10.0)
        meshes.append((str(path.relative_to(ROOT)), kind, mesh.vertices, mesh.faces))
    meshes.append(("perturbed cylinder 400x4^3", "object", *perturbed_cylinder()))
    sphere = trimesh.creation.icosphere(subdivisions=6, radius=0.05)
    meshes.append(("icosphere(6), all curved", "object", sphere.vertices, sphere.faces))

    print(f"load average {os.getloadavg()[0]:.2f} on {os.cpu_count()} cores")
    print("clusters: all, and how many are smaller than min_contact_area; facets: trimesh's groups of >= 2 coplanar faces")
    print(f"{'mesh':34s} {'faces':>7s} {'clusters':>8s} {'small':>5s} {'ms':>8s} {'facets':>7s} {'ms':>8s}  ratio")
    for name, kind, vertices, faces in meshes:
        runs = 5 if len(faces) > 20000 else 10
        clusters = cluster_mesh(vertices, faces, kind)
        ours = best_ms(lambda: cluster_mesh(vertices, faces, kind), runs)
        n_facets = len(trimesh.Trimesh(vertices, faces, process=False).facets)
        theirs = best_ms(lambda: trimesh.Trimesh(vertices, faces, process=False).facets, runs)
        tiny = int((clusters.area < ClusterParams().min_contact_area).sum())
        print(f"{name:34s} {len(faces):7d} {clusters.count:8d} {tiny:5d} {ours:8.1f} {n_facets:7d} {theirs:8.1f}  "
              f"{ours / theirs:5.2f}")


if __name__ == "__main__":
    main()

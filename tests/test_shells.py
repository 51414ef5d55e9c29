"""A part made of several closed shells, through `build-db --object` as a user meets it (README, "build-db").

Shells that overlap (a convex decomposition's output: five convex hulls overlapping pairwise, two
crossing boxes) or touch (boxes sharing a face) are one rigid part: the build joins them by a boolean
union and says so in a note; its mass and centre of mass are the union's, measured here independently
by Monte Carlo over the shells' own inside tests. Shells apart are refused with the gap in the message.
"""

import json

import numpy as np
import pytest
import trimesh

from conftest import assert_input_error

DENSITY = 2700.0   # kg/m^3, the default


def star(count=5, seed=0):
    """``count`` convex hulls of random points, spokes around the origin: each overlaps its neighbours."""
    rng = np.random.default_rng(seed)
    shells = []
    for k in range(count):
        R = trimesh.transformations.rotation_matrix(2 * np.pi * k / count, [0, 0, 1])[:3, :3]
        points = rng.normal(size=(40, 3)) * [0.02, 0.008, 0.008]
        shells.append(trimesh.convex.convex_hull(points @ R.T + R @ [0.012, 0.0, 0.0]))
    return shells


def boxes(*offsets, size=0.03):
    return [trimesh.creation.box([size] * 3).apply_translation(o) for o in offsets]


def inside_convex(shell, points, chunk=50_000):
    """Which ``points`` (N, 3) lie inside the convex ``shell``: behind every face's plane (its outward normal, through
    its first vertex). Exact, as trimesh's ray test ``contains`` is, and some 50 times faster."""
    assert shell.is_convex and shell.is_volume
    normals = shell.face_normals
    offsets = np.einsum("ij,ij->i", normals, shell.triangles[:, 0])
    return np.concatenate([np.all(block @ normals.T <= offsets, axis=1)
                           for block in np.array_split(points, max(1, len(points) // chunk))])


def union_by_sampling(shells, samples=400_000, seed=1):
    """Volume (m^3) and centre (3,) of the points inside any of the convex ``shells`` (Monte Carlo, each shell's
    face planes)."""
    lo = np.min([s.bounds[0] for s in shells], axis=0)
    hi = np.max([s.bounds[1] for s in shells], axis=0)
    points = np.random.default_rng(seed).uniform(lo, hi, size=(samples, 3))
    inside = np.zeros(samples, bool)
    for shell in shells:
        inside |= inside_convex(shell, points)
    return inside.mean() * np.prod(hi - lo), points[inside].mean(axis=0)


def build(dualarm, tmp_path, small_params, name, shells):
    trimesh.util.concatenate(shells).export(tmp_path / f"{name}.stl")
    out = tmp_path / f"{name}.h5"
    return dualarm("build-db", "--object", tmp_path / f"{name}.stl", "--out", out, "--params", small_params,
                   "--workers", "1"), out


SOLIDS = {
    "decomposition": (star(), True),                                  # the union measured by Monte Carlo
    "crossing_boxes": (boxes([0, 0, 0], [0.01, 0.005, 0.008]), True),
    "touching_boxes": (boxes([0, 0, 0], [0.03, 0.01, 0.005], [0.04, 0.04, 0.01]), False),  # face on face, offset: the sum
}


@pytest.mark.parametrize("name", sorted(SOLIDS))
def test_overlapping_or_touching_shells_build_as_one_part(dualarm, tmp_path, small_params, name):
    shells, overlap = SOLIDS[name]
    built, out = build(dualarm, tmp_path, small_params, name, shells)
    assert built.returncode == 0, built.stderr
    assert "Traceback" not in built.stderr
    assert f"its {len(shells)} closed shells overlap or touch: they were joined into one solid" in built.stderr
    info = json.loads(dualarm("inspect", out, "--json").stdout)
    total = sum(s.volume for s in shells)
    if overlap:   # Monte Carlo: ~0.5 % of the volume, ~0.1 mm of the centre (400 000 samples)
        volume, com = union_by_sampling(shells)
        assert info["mass"] == pytest.approx(volume * DENSITY, rel=0.02)
        assert np.allclose(info["com"], com, atol=3e-4)
        assert info["mass"] < 0.95 * total * DENSITY     # the overlap is counted once
    else:         # shells that only touch: the union is their sum (float32 STL coordinates)
        assert info["mass"] == pytest.approx(total * DENSITY, rel=1e-6)
        assert np.allclose(info["com"], sum(s.volume * s.center_mass for s in shells) / total, atol=1e-7)


@pytest.mark.parametrize("gap", [0.001, 0.0002])
def test_shells_apart_are_refused_with_the_gap(dualarm, tmp_path, small_params, gap):
    built, out = build(dualarm, tmp_path, small_params, "apart", boxes([0, 0, 0], [0.03 + gap, 0, 0]))
    assert_input_error(built, "consists of 2 separate parts", f"{gap * 1000:.3g} mm apart")
    assert not out.exists()


def test_an_overlapping_group_beside_a_loose_shell_is_refused(dualarm, tmp_path, small_params):
    built, _ = build(dualarm, tmp_path, small_params, "group", boxes([0, 0, 0], [0.02, 0, 0], [0.1, 0, 0]))
    assert_input_error(built, "consists of 2 separate parts", "50 mm apart")

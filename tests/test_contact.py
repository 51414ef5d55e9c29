"""The one contact model (geometry/contact.py): signed gaps, sinking, the touching set, stability.

Every expectation is a geometric fact worked out by hand or by trimesh, independently of the model.
"""

import time

import numpy as np
import pytest
import trimesh
from scipy.spatial.transform import Rotation

from dualarm_cli.geometry.contact import Fixtures, Surface
from dualarm_cli.params import ContactParams

TOP = 0.05                                   # the slab's top face (m)


def slab(subdivisions=0):
    mesh = trimesh.creation.box(extents=(1.0, 1.0, 0.1))
    for _ in range(subdivisions):
        mesh = mesh.subdivide()
    return mesh


def on_top(vertices, R=np.eye(3), lift=0.0, xy=(0.0, 0.0)):
    """The pose that puts the mesh's lowest point ``lift`` above the slab's top (negative: into it)."""
    T = np.eye(4)
    T[:3, :3] = R
    T[:3, 3] = [*xy, TOP + lift - (vertices @ R.T)[:, 2].min()]
    return T


def cube_on_slab():
    cube = trimesh.creation.box(extents=(0.04, 0.04, 0.04))
    table = slab()
    return cube, Fixtures([Surface("table", table.vertices, table.faces)], cube.vertices, cube.faces)


@pytest.mark.parametrize("lift", [0.0, 5e-5, -5e-4, -1.5e-3])
def test_a_cube_touching_or_sunk_within_the_allowance_rests_on_its_whole_bottom_face(lift):
    cube, fixtures = cube_on_slab()
    T = on_top(cube.vertices, lift=lift, xy=(0.1, -0.2))
    rest = fixtures.judge(T, np.zeros(3), 0.1)
    assert rest.ok, rest.reason
    assert rest.contact.gap == pytest.approx(lift, abs=1e-9)
    # the touching set is the bottom face: its corners, 2 cm from the centre of mass's vertical
    assert rest.margin == pytest.approx(0.02, abs=1e-6)
    xy = rest.contact.points[:, :2] - [0.1, -0.2]
    np.testing.assert_allclose([xy.min(axis=0), xy.max(axis=0)], [[-0.02, -0.02], [0.02, 0.02]], atol=1e-6)
    # on the cube's bottom face or the slab's top (they differ by the sink)
    z = rest.contact.points[:, 2]
    assert np.all((np.abs(z - TOP) < 1e-6) | (np.abs(z - TOP - min(lift, 0.0)) < 1e-6))
    np.testing.assert_allclose(rest.contact.normals, np.tile([0.0, 0.0, 1.0], (len(rest.contact.normals), 1)),
                               atol=1e-12)


def test_deeper_than_the_allowance_names_the_fixture_and_the_depth():
    cube, fixtures = cube_on_slab()
    for depth in (0.003, 0.012):
        rest = fixtures.judge(on_top(cube.vertices, lift=-depth), np.zeros(3), 0.1)
        assert not rest.ok
        assert f"sinks {depth * 1000:.2f} mm into fixture table" in rest.reason
    # the allowance is a parameter
    assert fixtures.judge(on_top(cube.vertices, lift=-0.003), np.zeros(3), 0.1, ContactParams(sink_allowance=0.004)).ok


def test_a_hovering_object_is_not_a_rest_but_may_be_a_start():
    cube, fixtures = cube_on_slab()
    T = on_top(cube.vertices, lift=0.001)
    assert fixtures.contact(T).gap == pytest.approx(0.001, abs=1e-9)
    rest = fixtures.judge(T, np.zeros(3), 0.1)
    assert not rest.ok and "hovers 1.00 mm above fixture table" in rest.reason
    assert fixtures.judge(T, np.zeros(3), 0.1, must_rest=False).ok


def test_a_cube_tipped_onto_an_edge_touches_along_the_edge_only_and_falls():
    cube, fixtures = cube_on_slab()
    T = on_top(cube.vertices, Rotation.from_euler("x", 0.2).as_matrix())
    contact = fixtures.contact(T)
    lowest = (cube.vertices @ T[:3, :3].T + T[:3, 3])[:, 2].min()
    assert contact.gap == pytest.approx(0.0, abs=1e-5) and lowest == pytest.approx(TOP, abs=1e-12)
    band = ContactParams().band
    assert np.all(contact.points[:, 2] <= TOP + band + 1e-6)                    # nothing hovering higher counts
    assert np.ptp(contact.points[:, 1]) <= band / np.sin(0.2) + band / np.cos(0.2)  # the edge, strips of the band
    assert not fixtures.judge(T, np.zeros(3), 0.1).ok


def test_the_touching_band_is_a_parameter():
    """Tilted so that the far edge hovers 0.35 mm: a band of 0.5 mm counts both edges, 0.2 mm one."""
    cube, fixtures = cube_on_slab()
    T = on_top(cube.vertices, Rotation.from_euler("x", np.arcsin(0.00035 / 0.04)).as_matrix())
    assert not fixtures.judge(T, np.zeros(3), 0.1).ok
    assert fixtures.judge(T, np.zeros(3), 0.1, ContactParams(band=0.0005)).ok


def test_the_model_does_not_depend_on_the_frame():
    cube, _ = cube_on_slab()
    table = slab()
    T = on_top(cube.vertices, lift=-0.001)
    R = Rotation.from_euler("xyz", [0.3, -0.7, 1.1]).as_matrix()
    turned = Fixtures([Surface("table", table.vertices @ R.T + [0.3, 0.1, -0.2], table.faces)], cube.vertices, cube.faces)
    T_turned = np.eye(4)
    T_turned[:3, :3], T_turned[:3, 3] = R, [0.3, 0.1, -0.2]
    a, b = cube_on_slab()[1].contact(T), turned.contact(T_turned @ T)
    assert a.gap == pytest.approx(b.gap, abs=1e-12)
    np.testing.assert_allclose(np.sort((a.points @ R.T + [0.3, 0.1, -0.2]).round(9), axis=0),
                               np.sort(b.points.round(9), axis=0), atol=1e-6)
    rest = turned.judge(T_turned @ T, np.zeros(3), 0.1, gravity=R @ [0.0, 0.0, -1.0])
    assert rest.ok and rest.margin == pytest.approx(0.02, abs=1e-6)


def test_a_sphere_on_the_slab_touches_at_its_lowest_point():
    sphere = trimesh.creation.icosphere(subdivisions=3, radius=0.03)
    table = slab()
    fixtures = Fixtures([Surface("table", table.vertices, table.faces)], sphere.vertices, sphere.faces)
    for sink in (0.0, 0.0015):
        T = on_top(sphere.vertices, lift=-sink)
        contact = fixtures.contact(T)
        assert contact.gap == pytest.approx(-sink, abs=2e-5)   # facets: depth along a facet normal differs a little
        low = T[2, 3] + sphere.vertices[:, 2].min()
        # the touching set lies within the band of the lowest point (on the sphere) or on the slab's top,
        # within a few millimetres of the lowest point's vertical
        z = contact.points[:, 2]
        assert np.all((z <= low + ContactParams().band + 1e-6) | (np.abs(z - TOP) < 1e-6))
        assert np.all(np.linalg.norm(contact.points[:, :2] - T[:2, 3], axis=1) < 0.01)


def test_a_large_flat_contact_is_a_bvh_query_not_points_times_triangles():
    """The review's case: a 386-vertex box on a 5,000-face plane took 4.2 s and 0.7 GB by brute force."""
    box = trimesh.creation.box(extents=(0.06, 0.04, 0.03))
    while len(box.vertices) < 386:
        box = box.subdivide()
    plane = trimesh.creation.box(extents=(1.0, 1.0, 0.1))
    while len(plane.faces) < 5000:
        plane = plane.subdivide()
    fixtures = Fixtures([Surface("plane", plane.vertices, plane.faces)], box.vertices, box.faces)
    T = on_top(box.vertices, xy=(0.013, 0.021))
    started = time.process_time()       # CPU seconds: wall time on a loaded machine measures the load too
    rest = fixtures.judge(T, np.zeros(3), 0.1)
    assert time.process_time() - started < 1.0
    assert rest.ok and rest.margin == pytest.approx(0.02, abs=1e-6)


def test_the_verdict_without_forces_is_the_lps():
    # forces=False decides without the LP where every contact can push straight against gravity and the centre
    # of mass lies over the polygon; elsewhere it solves the LP: the verdicts must be the LP's everywhere
    cube, fixtures = cube_on_slab()
    T = on_top(cube.vertices)
    skipped = solved = 0
    for tilt in np.radians([0.0, 10.0, 20.0, 24.0, 25.5, 26.0, 27.0, 35.0]):
        gravity = Rotation.from_euler("x", tilt).as_matrix() @ [0.0, 0.0, -1.0]
        for com_x in (0.0, 0.015, 0.0199, 0.0201, 0.03):
            com = np.array([com_x, 0.0, 0.0])
            exact = fixtures.judge(T, com, 0.1, gravity=gravity)
            quick = fixtures.judge(T, com, 0.1, gravity=gravity, forces=False)
            assert quick.ok == exact.ok, (np.degrees(tilt), com_x)
            if quick.equilibrium is None and quick.ok:
                skipped += 1
                assert np.degrees(tilt) < 24.8           # inside the inscribed cone of 8 generators at mu 0.5
            elif exact.equilibrium is not None:
                solved += 1
    assert skipped and solved


def test_the_sink_question_answers_as_the_whole_contact_model():
    """``Fixtures.sinks`` (the motion checks' question near a rest, without the touching set) says what the whole
    model's gap says, ``contact(T, exact_depth=False).gap < -depth``, for a cube and an L-bracket-like union of boxes
    standing, tipped and turned on the slab and beside its rim, above it, touching, and sunk less and more than the
    depth; and by hand: a cube sunk 1.5 mm sinks deeper than 1 mm, not deeper than 2 mm."""
    table = slab()
    ell = trimesh.util.concatenate([trimesh.creation.box(extents=(0.06, 0.02, 0.01)),
                                    trimesh.creation.box(extents=(0.01, 0.02, 0.05),
                                                         transform=trimesh.transformations.translation_matrix(
                                                             (0.025, 0.0, 0.02)))])
    rng = np.random.default_rng(7)
    answers = set()
    for mesh in (trimesh.creation.box(extents=(0.04, 0.04, 0.04)), ell):
        fixtures = Fixtures([Surface("table", table.vertices, table.faces)], mesh.vertices, mesh.faces)
        for _ in range(60):
            R = Rotation.from_rotvec(rng.normal(0, 0.3, 3) * rng.integers(0, 2)).as_matrix()
            xy = rng.choice([0.0, 0.49, 0.51]) * np.array([1.0, 0.0]) + rng.uniform(-0.01, 0.01, 2)
            T = on_top(mesh.vertices, R, lift=rng.uniform(-0.006, 0.004), xy=xy)
            gap = fixtures.contact(T, exact_depth=False).gap
            for depth in (0.0, 0.001, 0.002, 0.004):
                assert fixtures.sinks(T, depth) == (gap < -depth), (gap, depth)
                answers.add(gap < -depth)
    assert answers == {True, False}
    cube, fixtures = cube_on_slab()
    T = on_top(cube.vertices, lift=-0.0015)
    assert fixtures.sinks(T, 0.001) and not fixtures.sinks(T, 0.002)
    assert not fixtures.sinks(on_top(cube.vertices, lift=0.2), 0.0)        # far above: clear
    with pytest.raises(ValueError, match="depth must be at least 0"):
        fixtures.sinks(T, -0.001)

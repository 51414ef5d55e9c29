"""Support polygons and the static-equilibrium LP against textbook statics."""

import numpy as np
import pytest

from dualarm_cli.geometry.support import (convex_hull_2d, polygon_margin, static_equilibrium,
                                          support_margin)

MASS = 0.5


def box_corners(half_x=0.05, half_y=0.03, z=0.0):
    return np.array([[sx * half_x, sy * half_y, z] for sx in (-1, 1) for sy in (-1, 1)])


def test_hull_is_ccw_and_drops_interior_and_collinear_points():
    pts = np.array([[0, 0], [1, 0], [0.5, 0], [1, 1], [0, 1], [0.5, 0.5]], dtype=float)
    hull = convex_hull_2d(pts)
    assert len(hull) == 4
    signed_area = 0.5 * np.sum(hull[:, 0] * np.roll(hull[:, 1], -1) - np.roll(hull[:, 0], -1) * hull[:, 1])
    assert signed_area == pytest.approx(1.0)


def test_margin_is_distance_to_nearest_edge_inside_and_minus_distance_outside():
    square = convex_hull_2d(np.array([[0, 0], [1, 0], [1, 1], [0, 1]], dtype=float))
    assert polygon_margin(square, np.array([0.3, 0.5])) == pytest.approx(0.3)
    assert polygon_margin(square, np.array([1.5, 0.5])) == pytest.approx(-0.5)
    assert polygon_margin(square, np.array([2.0, 2.0])) == pytest.approx(-np.sqrt(2))
    segment = convex_hull_2d(np.array([[0, 0], [1, 0]], dtype=float))
    assert polygon_margin(segment, np.array([0.5, 0.0])) == pytest.approx(0.0)


def test_box_on_plane_stable_iff_com_over_the_support_polygon():
    corners = box_corners()
    up = np.tile([0.0, 0.0, 1.0], (4, 1))
    centred = np.array([0.01, 0.0, 0.04])
    assert support_margin(corners, centred).margin == pytest.approx(0.03)
    eq = static_equilibrium(corners, up, centred, MASS, mu=0.5)
    assert eq.feasible and eq.robustness > 0.1
    np.testing.assert_allclose(eq.forces.sum(axis=0), [0, 0, MASS * 9.80665], atol=1e-6)
    outside = np.array([0.07, 0.0, 0.04])
    assert support_margin(corners, outside).margin == pytest.approx(-0.02)
    assert not static_equilibrium(corners, up, outside, MASS, mu=0.5).feasible
    # A higher centre of mass over the same footprint does not change a flat support's verdict.
    assert static_equilibrium(corners, up, np.array([0.04, 0.0, 1.0]), MASS, mu=0.0).feasible


@pytest.mark.parametrize("angle_deg", [20.0, 35.0])
def test_box_on_incline_slides_iff_mu_below_tan_angle(angle_deg):
    angle = np.radians(angle_deg)
    R = np.array([[np.cos(angle), 0, -np.sin(angle)], [0, 1, 0], [np.sin(angle), 0, np.cos(angle)]])
    corners = box_corners() @ R.T
    normals = np.tile(R[:, 2], (4, 1))
    com = R @ np.array([0.0, 0.0, 0.02])
    assert not static_equilibrium(corners, normals, com, MASS, mu=0.9 * np.tan(angle)).feasible
    assert static_equilibrium(corners, normals, com, MASS, mu=1.2 * np.tan(angle)).feasible


def v_groove_bar(side=0.02, length=0.1):
    """A square bar lying flush in a 90-degree V-groove whose valley is the y axis."""
    n_left = np.array([1.0, 0.0, 1.0]) / np.sqrt(2)    # left face, normal into the bar
    n_right = np.array([-1.0, 0.0, 1.0]) / np.sqrt(2)
    d_left = np.array([-1.0, 0.0, 1.0]) / np.sqrt(2)   # up the left face
    d_right = np.array([1.0, 0.0, 1.0]) / np.sqrt(2)
    points, normals = [], []
    for y in (-length / 2, length / 2):
        for s in (0.0, side):
            points += [s * d_left + [0, y, 0], s * d_right + [0, y, 0]]
            normals += [n_left, n_right]
    com = (side / 2) * (d_left + d_right)
    return np.array(points), np.array(normals), com


def test_bar_in_v_groove_is_in_equilibrium_without_friction():
    points, normals, com = v_groove_bar()
    eq = static_equilibrium(points, normals, com, MASS, mu=0.0)
    assert eq.feasible
    np.testing.assert_allclose(eq.forces.sum(axis=0), [0, 0, MASS * 9.80665], atol=1e-6)
    # The same bar on the left face alone slides off a frictionless 45-degree slope.
    left = np.arange(0, len(points), 2)
    assert not static_equilibrium(points[left], normals[left], com, MASS, mu=0.0).feasible


@pytest.mark.parametrize("angle_deg", [60.0, 70.0])
def test_bar_leaning_on_wall_matches_the_ladder_problem(angle_deg):
    """Ladder with friction mu at floor and wall holds iff tan(angle) >= (1 - mu^2) / (2 mu)."""
    angle, length = np.radians(angle_deg), 0.2
    bottom = np.array([0.0, 0.0, 0.0])
    top = np.array([length * np.cos(angle), 0.0, length * np.sin(angle)])
    points = np.array([bottom + [0, -0.01, 0], bottom + [0, 0.01, 0], top + [0, -0.01, 0], top + [0, 0.01, 0]])
    normals = np.array([[0, 0, 1], [0, 0, 1], [-1, 0, 0], [-1, 0, 0]], dtype=float)
    com = (bottom + top) / 2
    mu_critical = -np.tan(angle) + np.sqrt(np.tan(angle) ** 2 + 1)  # root of mu^2 + 2 mu tan - 1 = 0
    assert not static_equilibrium(points, normals, com, MASS, mu=0.8 * mu_critical).feasible
    assert static_equilibrium(points, normals, com, MASS, mu=1.2 * mu_critical).feasible
    # Without the wall the bar falls whatever the friction.
    assert not static_equilibrium(points[:2], normals[:2], com, MASS, mu=2.0).feasible


def test_inside_loops_honours_holes():
    from dualarm_cli.geometry.support import inside_loops
    outer = np.array([[0, 0], [4, 0], [4, 4], [0, 4]], dtype=float)
    hole = np.array([[1, 1], [1, 3], [3, 3], [3, 1]], dtype=float)
    points = np.array([[0.5, 0.5], [2, 2], [5, 2], [3.5, 2]])
    assert inside_loops(points, [outer, hole]).tolist() == [True, False, False, True]

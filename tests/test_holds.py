"""Two hands holding a bar: the static equilibrium between the grasps and each hand's share of the weight."""

import numpy as np

from dualarm_cli.planning.holds import pad_contacts, two_hand_hold


def bar_held_at(x_right, x_left, half_width=0.02):
    """Pads squeezing a bar along y at x = x_right and x = x_left (world = object frame), normals into the bar."""
    points = np.array([[[x, half_width, 0.0], [x, -half_width, 0.0]] for x in (x_right, x_left)])
    normals = np.array([[[0.0, -1.0, 0.0], [0.0, 1.0, 0.0]]] * 2)
    return points, normals


def test_a_bar_held_at_both_ends_is_shared_by_the_lever_rule():
    points, normals = bar_held_at(-0.2, 0.2)
    for com_x, right_share in ((0.0, 0.5), (0.1, 0.25), (-0.1, 0.75)):
        hold = two_hand_hold(points, normals, [com_x, 0.0, 0.0], 2.0, (10.0, 10.0), mu=0.5)
        assert hold.feasible
        # the sum of the lifts is the weight; the split follows the moments about the centre of mass
        assert np.isclose(hold.share.sum(), 2.0, atol=1e-6)
        assert np.isclose(hold.share[0], 2.0 * right_share, atol=1e-6)
        assert np.allclose(hold.forces.sum(axis=(0, 1)), [0.0, 0.0, 2.0 * 9.80665], atol=1e-6)


def test_payload_and_friction_bound_the_hold():
    points, normals = bar_held_at(-0.2, 0.2)
    assert two_hand_hold(points, normals, [0.0, 0.0, 0.0], 2.0, (1.2, 1.2), mu=0.5).feasible
    assert not two_hand_hold(points, normals, [0.0, 0.0, 0.0], 2.0, (0.9, 0.9), mu=0.5).feasible  # 1 kg each needed
    # off-centre, the near hand lifts 1.5 kg of 2: more than a 1.2 kg arm
    assert not two_hand_hold(points, normals, [-0.1, 0.0, 0.0], 2.0, (1.2, 10.0), mu=0.5).feasible
    # without friction nothing holds a bar squeezed sideways
    assert not two_hand_hold(points, normals, [0.0, 0.0, 0.0], 2.0, (10.0, 10.0), mu=0.0).feasible


def test_pad_contacts_follow_the_tool_closing_axis():
    T_world_object = np.eye(4)
    T_world_object[:3, 3] = [1.0, 0.0, 0.5]
    T_object_tool = np.eye(4)
    T_object_tool[:3, :3] = [[0, -1, 0], [1, 0, 0], [0, 0, 1]]       # tool y along object -x
    contacts = np.array([[-0.01, 0.0, 0.0], [0.01, 0.0, 0.0]])       # +closing pad first: at object -x
    points, normals = pad_contacts(T_world_object, T_object_tool, contacts, np.array([0.0, 1.0, 0.0]))
    assert np.allclose(points, [[0.99, 0.0, 0.5], [1.01, 0.0, 0.5]])
    assert np.allclose(normals, [[1.0, 0.0, 0.0], [-1.0, 0.0, 0.0]])   # each pushes into the part

"""The records a user sees read back as they were written (dualarm_cli/contract/, docs/contract.md), and the one
rule of each field: finite numbers that are not bools, the contact parameters' limits, a placement line's fields."""

import json
from pathlib import Path

import numpy as np
import pytest

from dualarm_cli.contract.contact import CONTACT_KEYS, check_contact, contact_from_json, contact_to_json
from dualarm_cli.contract.fields import finite, is_finite_number, joint_map, whole
from dualarm_cli.contract.motion import motion_from_json, motion_to_json
from dualarm_cli.contract.placement import Placement, goal_from_json, placement_from_json, placement_to_json
from dualarm_cli.contract.plan import MotionAnswer, RobotRef, is_motion_answer, motion_answer_from_json
from dualarm_cli.contract.query import parse_query
from dualarm_cli.errors import InputError
from dualarm_cli.motion.records import Grip, Motion, Segment
from dualarm_cli.params import ContactParams
from dualarm_cli.poses import pose_to_json

T_OBJECT = np.array([[0.0, -1.0, 0.0, 0.7], [1.0, 0.0, 0.0, -0.2], [0.0, 0.0, 1.0, 0.05], [0.0, 0.0, 0.0, 1.0]])


@pytest.mark.parametrize("value, ok", [(1, True), (0.5, True), (-2.0, True), (True, False), (False, False),
                                       (float("nan"), False), (float("inf"), False), ("1", False), (None, False)])
def test_a_finite_number_is_never_a_bool_nor_text(value, ok):
    assert is_finite_number(value) is ok
    if not ok:
        with pytest.raises(InputError, match="where"):
            finite(value, "where")


def test_whole_numbers_and_joint_maps_name_the_field():
    assert whole(3, "n") == 3
    for bad in (True, 1.0, -1):
        with pytest.raises(InputError, match="goal_index must be a whole number >= 0"):
            whole(bad, "goal_index")
    assert joint_map({"a": 1, "b": 0.5}, "q") == {"a": 1.0, "b": 0.5}
    with pytest.raises(InputError, match="q.b"):
        joint_map({"a": 1, "b": True}, "q")


def test_contact_parameters_have_one_rule_for_flags_and_json():
    assert contact_from_json(contact_to_json(ContactParams()), "line") == ContactParams()
    from dualarm_cli.params import RANGES

    for name in CONTACT_KEYS:
        limits = RANGES[ContactParams][name]
        for bad in (limits.low if limits.above else limits.low - 1e-3, limits.high * 2, np.inf):
            given = {**contact_to_json(ContactParams()), name: bad}
            with pytest.raises(InputError, match=name):
                contact_from_json(given, "line")
            with pytest.raises(InputError, match=name):
                check_contact(ContactParams(**given), "--flags")
    with pytest.raises(InputError, match="exactly"):
        contact_from_json({"friction": 0.5}, "line")
    with pytest.raises(InputError, match="friction"):
        contact_from_json({"friction": True, "sink_allowance": 0.0, "band": 0.001}, "line")


def test_a_placement_line_reads_back_as_written_and_becomes_a_goal_candidate():
    placement = Placement(T_OBJECT, 0.004, 3, 12, np.array([[0.7, -0.2, 0.0], [0.72, -0.2, 0.0]]), 0.011, 0.35)
    contact = ContactParams(friction=0.3)
    line = json.loads(json.dumps(placement_to_json(placement, contact)))
    assert list(line) == ["pose", "distance", "object_cluster", "env_cluster", "contact_points", "stability_margin",
                          "robustness", "contact_params"]
    back, back_contact = placement_from_json(line, "line 1")
    np.testing.assert_allclose(back.T_world_object, T_OBJECT, atol=1e-12)
    assert (back.distance, back.object_cluster, back.env_cluster, back.stability_margin, back.robustness) == \
        (0.004, 3, 12, 0.011, 0.35)
    np.testing.assert_allclose(back.contact_points, placement.contact_points)
    assert back_contact == contact
    goal = goal_from_json(line, "--goal")
    assert goal.contact == contact
    np.testing.assert_allclose(goal.T_world_object, T_OBJECT, atol=1e-12)
    # only the pose is required; what is missing reads as NaN, cluster -1, no contact points, no contact parameters
    bare, bare_contact = placement_from_json({"pose": line["pose"]}, "line 1")
    assert np.isnan(bare.distance) and bare.object_cluster == -1 and bare.contact_points.shape == (0, 3)
    assert bare_contact is None
    with pytest.raises(InputError, match="distance"):
        placement_from_json({**line, "distance": "far"}, "line 1")


def test_a_query_line_takes_goals_as_poses_text_or_placement_lines():
    start = pose_to_json(T_OBJECT)
    query = parse_query(json.dumps({"id": "q", "start": start, "goal": ["0.7,0.4,0.05,0,0,0,1", {"pose": start}],
                                    "mass": 3}), "line 1")
    assert query.id == "q" and len(query.goals) == 2 and query.mass == 3.0 and query.strategy is None
    with pytest.raises(InputError, match="mass must be a number"):
        parse_query(json.dumps({"start": start, "goal": start, "mass": True}), "line 1")


def test_a_motion_answer_reads_back_with_its_grips():
    names = ("a", "b")
    held = {"right": Grip(np.eye(4), 0.04, grasp=7)}
    motion = Motion(names, (Segment("transit", ("right",), {}, T_OBJECT, np.array([0.0, 0.5]), np.zeros((2, 2))),
                            Segment("lift", ("right",), held, None, np.array([0.5, 1.0]), np.ones((2, 2)))))
    robot = RobotRef("r", Path("/r.toml"), Path("/r.urdf"), Path("/r.srdf"), (Path("/share"),),
                     {"right": "rt", "left": "lt"})
    obj = json.loads(json.dumps(MotionAnswer(robot, (), motion).to_json()))
    assert is_motion_answer(obj)
    back = motion_answer_from_json(obj)
    assert back.robot == robot and back.fixtures == ()
    again = motion_to_json(back.motion)
    assert [(g["kind"], g["arms"], g["t"], g["q"]) for g in again["segments"]] == \
        [(g["kind"], g["arms"], g["t"], g["q"]) for g in obj["motion"]["segments"]]
    assert again["joint_names"] == ["a", "b"] and again["duration"] == 1.0
    np.testing.assert_allclose(back.motion.segments[0].T_world_object, T_OBJECT, atol=1e-12)
    grip = back.motion.segments[1].holding["right"]
    assert grip.width == 0.04 and grip.grasp is None   # the JSON does not carry the grasp index
    obj["motion"]["segments"][1]["t"] = [0.4, 1.0]
    with pytest.raises(InputError, match=r"segments\[1\]\.t: starts at 0.4 s"):
        motion_from_json(obj["motion"], "motion")

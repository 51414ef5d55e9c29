import numpy as np
import pytest
from scipy.spatial.transform import Rotation

from dualarm_cli.errors import InputError
from dualarm_cli.poses import invert, parse_pose, pose_from_json, pose_to_json


def test_pose_json_round_trip_is_exact_to_rounding():
    rng = np.random.default_rng(0)
    for _ in range(20):
        T = np.eye(4)
        T[:3, :3] = Rotation.random(random_state=rng).as_matrix()
        T[:3, 3] = rng.normal(size=3)
        np.testing.assert_allclose(pose_from_json(pose_to_json(T)), T, atol=1e-12)


def test_parse_pose_accepts_both_forms():
    a = parse_pose("0.5,0,0.1,0,0,0,1")
    b = parse_pose('{"xyz": [0.5, 0, 0.1], "quat_xyzw": [0, 0, 0, 1]}')
    np.testing.assert_allclose(a, b)
    np.testing.assert_allclose(a[:3, 3], [0.5, 0, 0.1])


@pytest.mark.parametrize("text", ["1,2,3", "nan,0,0,0,0,0,1", "0,0,0,0,0,0,2", "{bad", '{"xyz": [0, 0, 0]}'])
def test_parse_pose_rejects_bad_input(text):
    with pytest.raises(InputError):
        parse_pose(text, "--start")


def test_invert_batched():
    rng = np.random.default_rng(1)
    T = np.tile(np.eye(4), (5, 1, 1))
    T[:, :3, :3] = Rotation.random(5, random_state=rng).as_matrix()
    T[:, :3, 3] = rng.normal(size=(5, 3))
    np.testing.assert_allclose(invert(T) @ T, np.tile(np.eye(4), (5, 1, 1)), atol=1e-12)

"""OMPL as motion/paths.py configures it (issue 23): the configured RRT-Connect range reaches OMPL's planner and
survives its set-up; a path whose pieces cross a wall thinner than the planner's motion step comes back mended,
free when swept at a step ten times finer than the sweep's, within the query's time limit."""

import time

import numpy as np
from ompl import base as ob

from dualarm_cli.motion.paths import make_planner, ompl_path, plan_path
from dualarm_cli.params import MotionParams


def _space_information(n: int) -> ob.SpaceInformation:
    space = ob.RealVectorStateSpace(n)
    bounds = ob.RealVectorBounds(n)
    for i in range(n):
        bounds.setLow(i, -3.0)
        bounds.setHigh(i, 3.0)
    space.setBounds(bounds)
    si = ob.SpaceInformation(space)
    si.setStateValidityChecker(lambda state: True)
    si.setup()
    return si


def test_the_configured_range_reaches_rrt_connect_and_survives_its_setup():
    params = MotionParams()
    assert params.planner == "RRTConnect" and params.planner_range > 0
    si = _space_information(14)
    planner = make_planner(si, params.planner, params.planner_range)
    planner.setProblemDefinition(ob.ProblemDefinition(si))
    planner.setup()
    assert planner.getRange() == params.planner_range
    default = make_planner(si, params.planner, 0.0)         # 0: OMPL's own, 20 % of the space's extent
    default.setProblemDefinition(ob.ProblemDefinition(si))
    default.setup()
    assert np.isclose(default.getRange(), 0.2 * np.sqrt(14 * 6.0**2))


class ThinWall:
    """A point in the plane; x in [0.5, 0.502] collides except for a door at y > 0.8 (a wall of 2 mm)."""

    checks = 0

    @staticmethod
    def hit(q: np.ndarray) -> np.ndarray:
        q = np.atleast_2d(q)
        return (q[:, 0] >= 0.5) & (q[:, 0] <= 0.502) & (q[:, 1] < 0.8)

    def states(self, q):
        return self.hit(q)

    def motion(self, waypoints, step=None):
        step = step or 0.001          # None: the check's own "continuous" resolution
        samples = [a + u * (b - a) for a, b in zip(waypoints[:-1], waypoints[1:])
                   for u in np.linspace(0, 1, int(np.ceil(np.abs(b - a).max() / step)) + 1)]
        return type("V", (), {"free": not self.hit(np.array(samples)).any()})

    def colliding_pairs(self, q):
        return ["point/wall"]


def test_a_path_across_a_wall_thinner_than_the_planner_step_comes_back_mended_within_its_time_limit():
    check = ThinWall()
    t0 = time.monotonic()
    path, planned = plan_path(check, np.array([0.0, 0.0]), np.array([1.0, 0.0]), np.array([-0.5, -0.5]),
                              np.array([1.5, 1.5]), 2.0, 7, 0.25, "test", planner_range=0.3)
    assert time.monotonic() - t0 < 2.5
    assert planned and np.allclose(path[0], [0, 0]) and np.allclose(path[-1], [1, 0])
    dense = np.concatenate([a + np.linspace(0, 1, 2000)[:, None] * (b - a) for a, b in zip(path[:-1], path[1:])])
    assert not ThinWall.hit(dense).any()                    # swept every 0.0005 rad or finer: never in the wall
    # OMPL's own path (the same seed and step) goes through the wall: the answer above was mended
    raw = ompl_path(check, np.array([0.0, 0.0]), np.array([1.0, 0.0]), np.array([-0.5, -0.5]), np.array([1.5, 1.5]),
                    2.0, 7, 0.25, "test", planner_range=0.3)
    assert ThinWall.hit(np.concatenate([a + np.linspace(0, 1, 2000)[:, None] * (b - a)
                                        for a, b in zip(raw[:-1], raw[1:])])).any()

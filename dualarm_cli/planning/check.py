"""`dualarm check PLAN.json`: rebuild the scene from a plan alone and check every claim of CONTRACT.md.

The checker trusts nothing the planner computed: it loads the robot from the plan's
description file, the object and fixture meshes from the plan's paths, and checks per
step, with pinocchio and coal:

- ``complete_q``: ``q`` names every non-fixed joint of the URDF, and nothing else;
- ``joint_limits``: every value within the URDF's limits;
- ``fingers``: each holding arm's finger joints are those of its jaw width, within the jaw range;
- ``fk.<side>``: the holding arm's tool frame is ``object_pose @ T_object_tool`` (1 mm, 0.01 rad);
- ``self_collision`` (SRDF pairs removed), ``robot_fixture_collision``,
  ``object_fixture_collision``, ``object_robot_collision`` (all links but the holding fingers);
- ``grasp_continuity``: an arm holding in two consecutive steps keeps its grasp (or the
  object stays put between them: it rests while the arm takes it again), and the object
  moves between two steps only in a hand that holds it in both;
- ``payload``: the arms that carry the object between two steps lift its mass together
  (the robot description's ``payload_kg`` per arm);
- ``stable`` at a step: when no arm carries the object on to the next step (it is let
  go: put down for a regrasp), or no arm holds it, it rests stably on the fixtures there;

and per plan: ``robot_description`` (the description still resolves to the plan's URDF,
SRDF and tool frames), ``start`` and ``goal`` (first and last object poses), ``stable``
(the goal's contacts with the fixtures hold the object in static equilibrium under
gravity with Coulomb friction, :func:`dualarm_cli.geometry.support.static_equilibrium`).
"""

from __future__ import annotations

import json
import sys
from dataclasses import dataclass
from pathlib import Path

import numpy as np
import pinocchio as pin

from ..errors import InputError
from ..geometry.contact import Fixtures, Surface
from ..io.meshes import check_readable_file, load_mesh
from ..io.robotfile import SIDES, load_robot_spec
from ..io.scene import Scene
from ..params import CheckParams
from ..poses import rotation_angle, transform_points
from ..robot.collision import CollisionChecker, scene_obstacles
from ..robot.model import Robot, load_robot
from .plan import Plan, plan_from_json


@dataclass(frozen=True)
class Failure:
    """A claim that does not hold: at ``step`` (index, None for the whole plan) named ``step_name``."""

    step: int | None
    step_name: str | None
    claim: str
    detail: str


@dataclass(frozen=True)
class Report:
    """The outcome of :func:`check_plan`: how many claims were checked and which failed."""

    checked: int
    failures: tuple[Failure, ...]

    @property
    def ok(self) -> bool:
        return not self.failures

    def to_json(self) -> dict:
        return {"status": "valid" if self.ok else "invalid", "checked": self.checked,
                "failures": [{"step": f.step, "step_name": f.step_name, "claim": f.claim, "detail": f.detail}
                             for f in self.failures]}


class _Tally:
    def __init__(self):
        self.checked = 0
        self.failures: list[Failure] = []

    def claim(self, ok: bool, claim: str, detail: str, step: int | None = None, name: str | None = None) -> bool:
        self.checked += 1
        if not ok:
            self.failures.append(Failure(step, name, claim, detail))
        return ok


def check_plan(plan: Plan, params: CheckParams = CheckParams()) -> Report:
    """Check every claim of the contract on ``plan``; :class:`InputError` if its files cannot be loaded."""
    tally = _Tally()
    spec = load_robot_spec(str(plan.robot.description))
    tally.claim(spec.urdf == plan.robot.urdf and spec.srdf == plan.robot.srdf
                and all(spec.arms[s].tool_frame == plan.robot.tool_frames[s] for s in SIDES),
                "robot_description", f"{spec.path} resolves to URDF {spec.urdf}, SRDF {spec.srdf} and tool frames "
                f"{ {s: spec.arms[s].tool_frame for s in SIDES} }, not to those of the plan")
    robot = load_robot(spec)
    mesh = load_mesh(plan.object.mesh, plan.object.scale, "plan: object.mesh")
    scene = Scene(path=plan.robot.description, robot=str(spec.path), fixtures=plan.fixtures)
    fixtures = scene_obstacles(scene)
    checker = CollisionChecker(robot, fixtures, (mesh.vertices, mesh.faces))
    geometry_data = pin.GeometryData(checker.geometry_model)
    data = checker.model.createData()
    names = robot.joint_names()

    _pose_claim(tally, plan.steps[0].T_world_object, plan.T_world_start, "start", params)
    _pose_claim(tally, plan.steps[-1].T_world_object, plan.T_world_goal, "goal", params)
    previous = None
    for k, step in enumerate(plan.steps):
        at = dict(step=k, name=step.name)
        missing = [n for n in names if n not in step.q]
        extra = [n for n in step.q if n not in names]
        if not tally.claim(not missing and not extra, "complete_q",
                           f"q lacks joints {missing} and names unknown joints {extra}", **at):
            continue
        q = np.array([step.q[n] for n in names])
        low, high = robot.model.lowerPositionLimit, robot.model.upperPositionLimit
        bad = [f"{n} = {v:.6g} outside [{lo:.6g}, {hi:.6g}]" for n, v, lo, hi in zip(names, q, low, high)
               if not lo - params.limit_slack <= v <= hi + params.limit_slack]
        tally.claim(not bad, "joint_limits", "; ".join(bad), **at)
        for side, held in step.holding.items():
            _grasp_claims(tally, robot, q, step.T_world_object, side, held, params, at)
        holding = tuple(s for s in SIDES if s in step.holding)
        groups = {
            "self_collision": checker.pair_mask(robot=True, fixtures=False),
            "robot_fixture_collision": checker.pair_mask(robot=False, fixtures=True),
            "object_robot_collision": checker.pair_mask(robot=False, fixtures=False, holding=holding,
                                                        object_fixtures=False),
            "object_fixture_collision": _only(checker.object_fixture_pairs, len(checker.geometry_model.collisionPairs)),
        }
        q_full = checker.full_configuration(q[None], step.T_world_object)[0]
        for claim, mask in groups.items():
            hits = _colliding_pairs(checker, data, geometry_data, q_full, mask)
            tally.claim(not hits, claim, "in contact: " + ", ".join(hits[:5]), **at)
        if previous is not None:
            carrying = _continuity_claims(tally, previous, step, params, at)
            if carrying:
                _payload_claim(tally, spec, plan.object.mass, carrying, at)
            else:      # let go between the steps: the object must rest on the fixtures meanwhile
                _stability_claim(tally, plan, previous.T_world_object, mesh.vertices, mesh.faces, fixtures, params,
                                 step=k - 1, name=previous.name)
        if not step.holding:
            _stability_claim(tally, plan, step.T_world_object, mesh.vertices, mesh.faces, fixtures, params, **at)
        previous = step
    _stability_claim(tally, plan, plan.T_world_goal, mesh.vertices, mesh.faces, fixtures, params)
    return Report(tally.checked, tuple(tally.failures))


def _pose_claim(tally: _Tally, T_got: np.ndarray, T_want: np.ndarray, claim: str, params: CheckParams) -> None:
    dp, dr = _pose_error(T_got, T_want)
    step = 0 if claim == "start" else None
    tally.claim(dp <= params.fk_position and dr <= params.fk_rotation, claim,
                f"the {'first' if claim == 'start' else 'last'} step's object_pose is {dp * 1000:.3f} mm and "
                f"{dr:.4f} rad from the plan's {claim}", step=step)


def _pose_error(T_a: np.ndarray, T_b: np.ndarray) -> tuple[float, float]:
    return float(np.linalg.norm(T_a[:3, 3] - T_b[:3, 3])), float(rotation_angle(T_a[:3, :3].T @ T_b[:3, :3]))


def _grasp_claims(tally: _Tally, robot: Robot, q: np.ndarray, T_world_object: np.ndarray, side: str, held,
                  params: CheckParams, at: dict) -> None:
    gripper = robot.spec.arms[side].gripper
    fingers = q[robot.finger_index[side]]
    expected = gripper.finger_offset + gripper.finger_per_width * held.width
    in_range = gripper.min_width - params.finger_slack <= held.width <= gripper.max_width + params.finger_slack
    tally.claim(in_range and np.allclose(fingers, expected, atol=params.finger_slack, rtol=0), "fingers",
                f"{side} jaw width {held.width:.6g} m (range {gripper.min_width:g}..{gripper.max_width:g}) needs "
                f"finger joints {expected.round(6).tolist()}, q has {fingers.round(6).tolist()}", **at)
    arm = robot.arms[side]
    T_world_tool = arm.fk(q[arm.q_index])
    dp, dr = _pose_error(T_world_tool, T_world_object @ held.T_object_tool)
    tally.claim(dp <= params.fk_position and dr <= params.fk_rotation, f"fk.{side}",
                f"the {side} tool frame is {dp * 1000:.3f} mm and {dr:.4f} rad from object_pose @ T_object_tool", **at)


def _continuity_claims(tally: _Tally, before, after, params: CheckParams, at: dict) -> list[str]:
    """``grasp_continuity`` between two steps; returns the arms that carry the object between them.

    An arm holding in both steps keeps its grasp, unless the object stays where it is (then
    it rests on the fixtures while the arm lets go and takes it again: the ``stable`` claim of
    the earlier step says whether it can). The object moves only with an arm that keeps its grasp.
    """
    dp, dr = _pose_error(before.T_world_object, after.T_world_object)
    moves = dp > params.same_grasp or dr > params.same_grasp
    carrying, changed = [], []
    for side in (s for s in SIDES if s in before.holding and s in after.holding):
        a, b = before.holding[side], after.holding[side]
        gp, gr = _pose_error(a.T_object_tool, b.T_object_tool)
        if gp <= params.same_grasp and gr <= params.same_grasp and abs(a.width - b.width) <= params.same_grasp:
            carrying.append(side)
        elif moves:
            changed.append(f"the {side} arm's grasp changes by {gp * 1000:.3f} mm, {gr:.4f} rad, "
                           f"{abs(a.width - b.width) * 1000:.3f} mm of width while the object moves")
    if moves and not carrying and not changed:
        changed.append(f"the object moves {dp * 1000:.3f} mm, {dr:.4f} rad from step {before.name!r} "
                       "with no arm holding it in both steps")
    tally.claim(not changed, "grasp_continuity", "; ".join(changed), **at)
    return carrying


def _payload_claim(tally: _Tally, spec, mass: float, carrying: list[str], at: dict) -> None:
    """The arms that carry the object into this step lift its mass together (``payload_kg`` per arm)."""
    capacity = spec.payload_kg * len(carrying)
    tally.claim(mass <= capacity, "payload", f"the object's {mass:g} kg are carried by {len(carrying)} arm(s) "
                f"({', '.join(carrying) or 'none'}) of {spec.payload_kg:g} kg payload each", **at)


def _only(pairs: np.ndarray, n: int) -> np.ndarray:
    mask = np.zeros(n, bool)
    mask[pairs] = True
    return mask


def _colliding_pairs(checker: CollisionChecker, data, geometry_data, q_full: np.ndarray, mask: np.ndarray) -> list[str]:
    """Names ``"a/b"`` of the pairs of ``mask`` in collision at the full configuration ``q_full``."""
    gm = checker.geometry_model
    for k in range(len(gm.collisionPairs)):
        if mask[k]:
            geometry_data.activateCollisionPair(k)
        else:
            geometry_data.deactivateCollisionPair(k)
    pin.computeCollisions(checker.model, data, gm, geometry_data, q_full, False)
    hits = []
    for k in np.flatnonzero(mask):
        if geometry_data.collisionResults[int(k)].isCollision():
            pair = gm.collisionPairs[int(k)]
            hits.append(f"{gm.geometryObjects[pair.first].name}/{gm.geometryObjects[pair.second].name}")
    return hits


def _stability_claim(tally: _Tally, plan: Plan, T: np.ndarray, vertices: np.ndarray, faces: np.ndarray, fixtures,
                     params: CheckParams, step: int | None = None, name: str | None = None) -> None:
    """The object at ``T`` rests on the fixtures in static equilibrium (the goal; a step where no arm holds it),
    judged with the contact parameters the plan carries."""
    surfaces = [Surface(fx.name, transform_points(fx.T_world_obstacle, fx.vertices), fx.faces) for fx in fixtures]
    rest = Fixtures(surfaces, vertices, faces).judge(T, plan.object.com, plan.object.mass, plan.contact)
    where = "at the goal" if step is None else "resting unheld at this step"
    tally.claim(rest.ok, "stable", f"{where} the object {rest.reason}", step=step, name=name)


def read_plan_file(path: Path | str) -> Plan:
    """The plan in a JSON file (or ``-`` for stdin); :class:`InputError` if it is not a well-formed plan."""
    if str(path) == "-":
        text, what = sys.stdin.read(), "plan on stdin"
    else:
        path = check_readable_file(Path(path), "plan file")
        what = f"plan file {path}"
        try:
            text = path.read_text(encoding="utf-8")
        except UnicodeDecodeError:
            raise InputError(f"{what}: not UTF-8 text; give the output of `dualarm plan-pickplace`") from None
    try:
        obj = json.loads(text)
    except json.JSONDecodeError as exc:
        raise InputError(f"{what}: malformed JSON ({exc.msg} at line {exc.lineno}); give the output of "
                         "`dualarm plan-pickplace`") from None
    return plan_from_json(obj, what)

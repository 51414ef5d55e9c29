"""The claims about a plan's key postures (``steps``), its object, start and goal (docs/check.md)."""

from __future__ import annotations

import numpy as np

from ..io.robotfile import SIDES
from ..params import BAND_TOLERANCE
from .cell import Cell, Tally, pose_error
from .contact import equilibrium
from .document import Grasp, StepDoc


def check_steps(cell: Cell, tally: Tally) -> None:
    doc, params, robot = cell.doc, cell.params, cell.robot
    _pose_claim(tally, doc.steps[0].T_world_object, doc.T_world_start, "start", params, step=0)
    _pose_claim(tally, doc.steps[-1].T_world_object, doc.T_world_goal, "goal", params)
    _mass_claims(cell, tally)
    carrying = [_carriers(a, b, params) for a, b in zip(doc.steps, doc.steps[1:])]
    let_go = [k for k, arms in enumerate(carrying) if not arms]
    rests = [doc.T_world_start, doc.T_world_goal] + [doc.steps[k].T_world_object for k in let_go]
    cell.rest_poses = rests
    for k, step in enumerate(doc.steps):
        at = dict(step=k, step_name=step.name)
        missing = [n for n in robot.names if n not in step.q]
        extra = [n for n in step.q if n not in robot.names]
        if not tally.claim(not missing and not extra, "complete_q",
                           f"q lacks joints {missing} and names unknown joints {extra}", **at):
            continue
        q = np.array([step.q[n] for n in robot.names])
        joint_limits_claim(tally, robot, q, params, "joint_limits", at)
        robot.frames(q)
        for side, grasp in step.holding.items():
            fingers_claim(tally, robot, q, side, grasp, params, "fingers", at)
            T_world_tool = robot.tool_pose(side)
            dp, dr = pose_error(T_world_tool, step.T_world_object @ grasp.T_object_tool)
            tally.claim(dp <= params.fk_position and dr <= params.fk_rotation, f"fk.{side}",
                        f"the {side} tool frame is {dp * 1000:.3f} mm and {dr:.4f} rad from object_pose @ T_object_tool",
                        **at)
        resting = any(pose_error(step.T_world_object, T)[0] <= params.same_pose
                      and pose_error(step.T_world_object, T)[1] <= params.same_pose for T in rests)
        _collision_claims(cell, tally, q, step, resting, at)
        if k > 0:
            _continuity_claim(tally, doc.steps[k - 1], step, carrying[k - 1], params, at)
            if carrying[k - 1]:
                capacity = cell.spec.payload_kg * len(carrying[k - 1])
                tally.claim(doc.object_mass <= capacity, "payload",
                            f"the object's {doc.object_mass:g} kg are carried by {len(carrying[k - 1])} arm(s) "
                            f"({', '.join(carrying[k - 1])}) of {cell.spec.payload_kg:g} kg payload each", **at)
        if k in let_go or not step.holding:
            stability_claim(cell, tally, step.T_world_object, "resting unheld at this step", **at)
    stability_claim(cell, tally, doc.T_world_goal, "at the goal")


def _pose_claim(tally: Tally, T_got, T_want, claim: str, params, **at) -> None:
    dp, dr = pose_error(T_got, T_want)
    tally.claim(dp <= params.fk_position and dr <= params.fk_rotation, claim,
                f"the {'first' if claim == 'start' else 'last'} step's object_pose is {dp * 1000:.3f} mm and "
                f"{dr:.4f} rad from the plan's {claim}", **at)


def _mass_claims(cell: Cell, tally: Tally) -> None:
    """``com``: the plan's centre of mass is the mesh's; ``mass``: it implies a density solids have."""
    doc, params = cell.doc, cell.params
    off = float(np.linalg.norm(doc.object_com - cell.com))
    tally.claim(off <= params.com_tolerance, "com",
                f"the plan's centre of mass {np.round(doc.object_com, 6).tolist()} is {off * 1000:.2f} mm from the "
                f"mesh's {np.round(cell.com, 6).tolist()} (object frame)")
    density = doc.object_mass / cell.volume
    low, high = params.density_range
    said = (f"the plan's {doc.object_mass:g} kg in the mesh's {cell.volume * 1e6:.3g} cm^3 is {density:.4g} kg/m^3 "
            f"(at the default 2,700 kg/m^3 it would weigh {2700 * cell.volume:.3g} kg)")
    # too light is the dangerous error (the payload claim would pass an object too heavy to lift); too heavy only
    # makes the plan more careful than it needs to be (a user may give the mass of more than the meshed part)
    tally.claim(density >= low, "mass", f"{said}: lighter than air ({low:g} kg/m^3)")
    if density > high:
        tally.notes.append(f"{said}: denser than any solid ({high:g} kg/m^3, osmium); the payload claim used it")


def joint_limits_claim(tally: Tally, robot, q: np.ndarray, params, claim: str, at: dict) -> bool:
    bad = [f"{n} = {v:.6g} outside [{lo:.6g}, {hi:.6g}]" for n, v, lo, hi in zip(robot.names, q, robot.lower, robot.upper)
           if not lo - params.limit_slack <= v <= hi + params.limit_slack]
    return tally.claim(not bad, claim, "; ".join(bad[:5]), **at)


def fingers_claim(tally: Tally, robot, q: np.ndarray, side: str, grasp: Grasp, params, claim: str, at: dict) -> bool:
    g = robot.spec.arms[side].gripper
    fingers = q[robot.finger_index[side]]
    expected = g.finger_offset + g.finger_per_width * grasp.width
    in_range = g.min_width - params.finger_slack <= grasp.width <= g.max_width + params.finger_slack
    return tally.claim(in_range and np.allclose(fingers, expected, atol=params.finger_slack, rtol=0), claim,
                       f"{side} jaw width {grasp.width:.6g} m (range {g.min_width:g}..{g.max_width:g}) needs finger "
                       f"joints {expected.round(6).tolist()}, q has {fingers.round(6).tolist()}", **at)


def _carriers(a: StepDoc, b: StepDoc, params) -> list[str]:
    """The arms holding the object in both steps with the same grasp: they carry it from ``a`` to ``b``."""
    out = []
    for side in (s for s in SIDES if s in a.holding and s in b.holding):
        ga, gb = a.holding[side], b.holding[side]
        dp, dr = pose_error(ga.T_object_tool, gb.T_object_tool)
        if dp <= params.same_grasp and dr <= params.same_grasp and abs(ga.width - gb.width) <= params.same_grasp:
            out.append(side)
    return out


def _continuity_claim(tally: Tally, before: StepDoc, after: StepDoc, carrying: list[str], params, at: dict) -> None:
    """``grasp_continuity``: the object moves only in a hand that keeps its grasp; a grasp changes only at rest."""
    dp, dr = pose_error(before.T_world_object, after.T_world_object)
    moves = dp > params.same_grasp or dr > params.same_grasp
    changed = [f"the {s} arm's grasp changes while the object moves {dp * 1000:.3f} mm, {dr:.4f} rad"
               for s in SIDES if s in before.holding and s in after.holding and s not in carrying and moves]
    if moves and not carrying and not changed:
        changed.append(f"the object moves {dp * 1000:.3f} mm, {dr:.4f} rad from step {before.name!r} with no arm "
                       "holding it in both steps")
    tally.claim(not changed, "grasp_continuity", "; ".join(changed), **at)


def _collision_claims(cell: Cell, tally: Tally, q: np.ndarray, step: StepDoc, resting: bool, at: dict) -> None:
    world, robot = cell.world, cell.robot
    world.set_configuration(q)
    pairs = world.self_collisions()
    tally.claim(not pairs, "self_collision", "in contact: " + ", ".join(
        f"{robot.shapes[i].name}/{robot.shapes[j].name}" for i, j in pairs[:5]), **at)
    hits = world.robot_fixture_collisions()
    tally.claim(not hits, "robot_fixture_collision", "in contact: " + ", ".join(
        f"{robot.shapes[i].name}/{world.fixtures[f].name}" for i, f in hits[:5]), **at)
    world.place_object(step.T_world_object)
    exempt = set().union(*(robot.fingers[s] for s in step.holding)) if step.holding else set()
    links = sorted(world.object_robot_collisions() - exempt)
    tally.claim(not links, "object_robot_collision", "the object touches " + ", ".join(world.shape_names(links[:5])),
                **at)
    object_fixture_claim(cell, tally, step.T_world_object, resting, "object_fixture_collision", at)


def object_fixture_claim(cell: Cell, tally: Tally, T_world_object: np.ndarray, resting: bool, claim: str,
                         at: dict) -> bool:
    """The object is clear of the fixtures, or (``resting``) sinks into them no deeper than the allowance."""
    world = cell.world
    world.place_object(T_world_object)
    hits = world.object_fixture_collisions()
    if not hits:
        return tally.claim(True, claim, "", **at)
    names = ", ".join(world.fixtures[k].name for k in sorted(hits))
    if not resting:
        return tally.claim(False, claim, f"the object, not resting here, touches {names}", **at)
    rest = cell.rest(T_world_object)
    allowance = cell.contact["sink_allowance"]
    return tally.claim(rest.gap >= -allowance, claim, f"the object sinks {-rest.gap * 1000:.3f} mm into "
                       f"{', '.join(rest.fixtures)}, deeper than the {allowance * 1000:g} mm allowance", **at)


def stability_claim(cell: Cell, tally: Tally, T_world_object: np.ndarray, where: str, **at) -> None:
    """``stable``: the object touches the fixtures (gap within the band, sunk no deeper than the allowance) and its
    touching set holds it in static equilibrium under gravity with the plan's friction."""
    rest, contact, params = cell.rest(T_world_object), cell.contact, cell.params
    com = T_world_object[:3, :3] @ cell.com + T_world_object[:3, 3]
    if not rest.gap <= contact["band"] + BAND_TOLERANCE:   # the contract's band rule (inclusive)
        detail = (f"{where} the object does not touch the fixtures (smallest gap "
                  f"{rest.gap * 1000:.4f} mm, band {contact['band'] * 1000:g} mm)")
        tally.claim(False, "stable", detail, **at)
        return
    residual = equilibrium(rest.points, rest.normals, com, contact["friction"], cell.size, params.friction_edges)
    tally.claim(residual <= params.equilibrium_tolerance, "stable",
                f"{where} the object touches {', '.join(rest.fixtures)} at {len(rest.points)} points (within "
                f"{contact['band'] * 1000:g} mm of its smallest gap {rest.gap * 1000:.3f} mm) and no forces inside "
                f"the friction cones (mu {contact['friction']:g}) balance gravity (residual {residual:.3g} weights)",
                **at)

"""The robot as MuJoCo bodies, joints, collision geoms, sites and servos, built with ``mujoco.MjSpec`` from the
models pinocchio reads out of the URDF and SRDF (dualarm_cli/robot/model.py): the planner's own robot, shape for
shape.

- One body per pinocchio joint (fixed links merged into their joint's body, as pinocchio does), the base
  links in one static body ``robot_base``; revolute and prismatic joints on their axes with the URDF's limits.
- Collision shapes: boxes, cylinders, spheres and capsules as MuJoCo primitives; a mesh (Baxter's torso and
  pedestal, from DAE) as its convex hull, MuJoCo's own treatment of a mesh (with ``decompose_meshes``, its
  coacd pieces, :mod:`.decompose`, cached by mesh hash: 110 pieces and 80 s once for Baxter's torso).
- Collision pairs: MuJoCo's parent filter is off; every pair of bodies none of whose geometry pairs the
  planner checks (adjacent links and the SRDF's disabled pairs) gets an ``<exclude>``.
- URDF ``<mimic>`` joints become joint equalities (``q_follower = offset + multiplier q_leader``).
- Inertias: see :func:`sanitize_inertia`. Every robot body has ``gravcomp = 1``: MuJoCo applies the robot's
  own weight back as a passive force, so the servos (clamped to the URDF's effort limits) carry the motion and
  the payload; Baxter's shoulder is held up by springs, its 50 N m ``right_s1`` limit does not carry the arm's
  weight at full reach.
"""

from __future__ import annotations

import xml.etree.ElementTree as ET
from dataclasses import dataclass, field

import numpy as np
import pinocchio as pin

from ..errors import InputError
from ..robot.model import Robot
from .decompose import convex_pieces
from .shapes import add_pieces, quat_wxyz

_AXES = {"X": (1.0, 0.0, 0.0), "Y": (0.0, 1.0, 0.0), "Z": (0.0, 0.0, 1.0)}


@dataclass
class RobotParts:
    """What the replay needs to know of the robot's MuJoCo elements, by name."""

    bodies: dict[int, str] = field(default_factory=dict)        # pinocchio joint id -> body name
    finger_bodies: dict[str, list[str]] = field(default_factory=dict)   # side -> the bodies of its fingers
    sanitized: list[str] = field(default_factory=list)          # what sanitize_inertia changed, one line a body
    tool_sites: dict[str, str] = field(default_factory=dict)    # side -> site name of the tool frame
    self_pairs: int = 0                                          # the planner's robot-robot geometry pairs


def add_robot(spec, robot: Robot, sim, decompose_meshes: bool = False) -> RobotParts:
    """Add ``robot`` to ``spec`` (its bodies, geoms, excludes, mimic equalities, tool sites); a mesh shape is its
    convex hull unless ``decompose_meshes`` (coacd pieces, see the module's docstring)."""
    model, geometry = robot.model, robot.collision_model
    parts = RobotParts()
    base = spec.worldbody.add_body(name="robot_base")
    parts.bodies[0] = "robot_base"
    bodies = {0: base}
    points = _geometry_points(geometry)
    for j in range(1, model.njoints):
        placement = model.jointPlacements[j]
        body = bodies[model.parents[j]].add_body(name=model.names[j], pos=placement.translation,
                                                 quat=quat_wxyz(placement.rotation))
        bodies[j] = body
        parts.bodies[j] = model.names[j]
        _add_joint(body, model, j, sim)
        inertia = model.inertias[j]
        mass, inertia_matrix, note = sanitize_inertia(model.names[j], inertia.mass, inertia.lever,
                                                      inertia.inertia, points.get(j))
        if note:
            parts.sanitized.append(note)
        body.mass, body.ipos = mass, inertia.lever
        body.fullinertia = inertia_matrix[[0, 1, 2, 0, 0, 1], [0, 1, 2, 1, 2, 2]]
        body.explicitinertial = True
        body.gravcomp = 1.0   # the robot's own weight is compensated outside the servos (Baxter: springs and its model)
    geom_names = {obj.name: _add_geom(spec, bodies[obj.parentJoint], obj, decompose_meshes)
                  for obj in geometry.geometryObjects}
    parts.finger_bodies = {side: [model.names[j] for j in ids] for side, ids in robot.finger_joint_ids.items()}
    for side, arm in robot.spec.arms.items():
        frame = model.frames[model.getFrameId(arm.tool_frame)]
        site = f"tool_{side}"
        bodies[frame.parentJoint].add_site(name=site, pos=frame.placement.translation,
                                           quat=quat_wxyz(frame.placement.rotation))
        parts.tool_sites[side] = site
    _add_self_pairs(spec, geometry, parts, geom_names, sim)
    _add_mimics(spec, robot)
    return parts


def sanitize_inertia(name: str, mass: float, com: np.ndarray, inertia: np.ndarray, points: np.ndarray | None,
                     min_mass: float = 1e-3) -> tuple[float, np.ndarray, str]:
    """A physical mass and rotational inertia (about the centre of mass) for one body, and a note if changed.

    A mass under ``min_mass`` (kg) is raised to it. No mass distribution inside a ball of radius ``R`` about
    its centre of mass has a principal moment above ``m R^2``; a URDF inertia above ``m (2 R)^2``, ``R`` the
    farthest point of the body's collision geometry from its centre of mass (Baxter's fingers: 30 g with
    0.02 kg m^2, a radius of gyration of 0.8 m on a 12 cm finger), is replaced by that of the geometry's
    bounding box filled uniformly with the mass. The factor 2 leaves alone a link whose collision shapes are
    smaller than the link (Baxter's head: two 1 mm spheres on a 1 kg display, radius of gyration 0.11 m).
    Principal moments are then made positive and to satisfy the triangle inequality (``I_a + I_b >= I_c``)
    that MuJoCo checks.
    """
    notes = []
    if mass < min_mass:
        notes.append(f"mass {mass:.3g} kg raised to {min_mass:g}")
        mass = min_mass
    inertia = 0.5 * (np.asarray(inertia, float) + np.asarray(inertia, float).T)
    if points is not None and len(points):
        radius = float(np.linalg.norm(points - com, axis=1).max())
        largest = float(np.linalg.eigvalsh(inertia).max())
        if largest > mass * (2.0 * radius) ** 2:
            size = points.max(axis=0) - points.min(axis=0)
            box = mass / 12.0 * np.diag([size[1] ** 2 + size[2] ** 2, size[0] ** 2 + size[2] ** 2,
                                         size[0] ** 2 + size[1] ** 2])
            notes.append(f"inertia {largest:.3g} kg m^2 exceeds mass x (2 x extent {radius:.3f} m)^2; "
                         f"the {size[0]:.3f} x {size[1]:.3f} x {size[2]:.3f} m box's used")
            inertia = box
    values, vectors = np.linalg.eigh(inertia)
    fixed = np.maximum(values, 1e-9)
    for _ in range(3):
        fixed = np.minimum(fixed, [fixed[1] + fixed[2], fixed[0] + fixed[2], fixed[0] + fixed[1]])
    if np.any(np.abs(fixed - values) > 1e-12) and not notes:
        notes.append(f"principal moments {np.round(values, 9).tolist()} made positive and triangular")
    return mass, vectors @ np.diag(fixed) @ vectors.T, (f"{name}: " + "; ".join(notes)) if notes else ""


def _add_joint(body, model: pin.Model, j: int, sim) -> None:
    import mujoco

    kind = model.joints[j].shortname()
    if kind.startswith("JointModelR") or kind.startswith("JointModelP"):
        prismatic = kind.startswith("JointModelP")
        letter = kind.removeprefix("JointModelR").removeprefix("JointModelP")
        if letter in _AXES:
            axis = _AXES[letter]
        elif letter in ("evoluteUnaligned", "rismaticUnaligned"):
            axis = tuple(np.asarray(model.joints[j].extract().axis, float))
        else:
            raise InputError(f"robot: joint {model.names[j]!r} of type {kind} cannot be simulated")
    else:
        raise InputError(f"robot: joint {model.names[j]!r} of type {kind} cannot be simulated (revolute and "
                         "prismatic only)")
    i = model.idx_qs[j]
    body.add_joint(name=model.names[j], axis=axis, limited=True,
                   type=mujoco.mjtJoint.mjJNT_SLIDE if prismatic else mujoco.mjtJoint.mjJNT_HINGE,
                   range=[model.lowerPositionLimit[i], model.upperPositionLimit[i]],
                   armature=sim.finger_armature if prismatic else sim.armature)


def _add_geom(spec, body, obj, decompose: bool) -> list[str]:
    """The geom(s) of one pinocchio collision object; returns their names."""
    import coal
    import mujoco

    g, placement = obj.geometry, obj.placement
    pos, quat = placement.translation, quat_wxyz(placement.rotation)
    T = mujoco.mjtGeom
    if isinstance(g, coal.Box):
        body.add_geom(name=obj.name, type=T.mjGEOM_BOX, size=g.halfSide, pos=pos, quat=quat)
        return [obj.name]
    if isinstance(g, coal.Cylinder):
        body.add_geom(name=obj.name, type=T.mjGEOM_CYLINDER, size=[g.radius, g.halfLength, 0], pos=pos, quat=quat)
        return [obj.name]
    if isinstance(g, coal.Capsule):
        body.add_geom(name=obj.name, type=T.mjGEOM_CAPSULE, size=[g.radius, g.halfLength, 0], pos=pos, quat=quat)
        return [obj.name]
    if isinstance(g, coal.Sphere):
        body.add_geom(name=obj.name, type=T.mjGEOM_SPHERE, size=[g.radius, 0, 0], pos=pos, quat=quat)
        return [obj.name]
    if isinstance(g, coal.BVHModelBase):
        vertices, faces = _mesh_arrays(obj)
        pieces = convex_pieces(vertices, faces) if decompose else [vertices]
        return add_pieces(spec, body, obj.name, pieces, placement.homogeneous)
    raise InputError(f"robot: collision shape {obj.name!r} of type {type(g).__name__} cannot be simulated")


def _mesh_arrays(obj) -> tuple[np.ndarray, np.ndarray]:
    g = obj.geometry
    vertices = np.array(g.vertices(), dtype=float) * np.asarray(obj.meshScale)
    faces = np.array([[t[0], t[1], t[2]] for t in (g.tri_indices(i) for i in range(g.num_tris))], dtype=np.int64)
    return vertices, faces


def _geometry_points(geometry) -> dict[int, np.ndarray]:
    """Per joint body, points (N, 3) in its frame bounding its collision geometry (box corners of primitives)."""
    import coal

    out: dict[int, list] = {}
    signs = np.array([[x, y, z] for x in (-1, 1) for y in (-1, 1) for z in (-1, 1)], float)
    for obj in geometry.geometryObjects:
        g = obj.geometry
        if isinstance(g, coal.Box):
            local = signs * g.halfSide
        elif isinstance(g, (coal.Cylinder, coal.Capsule)):
            local = signs * [g.radius, g.radius, g.halfLength + (g.radius if isinstance(g, coal.Capsule) else 0)]
        elif isinstance(g, coal.Sphere):
            local = signs * g.radius
        elif isinstance(g, coal.BVHModelBase):
            local = _mesh_arrays(obj)[0]
        else:
            continue
        H = obj.placement.homogeneous
        out.setdefault(obj.parentJoint, []).append(local @ H[:3, :3].T + H[:3, 3])
    return {j: np.vstack(p) for j, p in out.items()}


def _add_self_pairs(spec, geometry, parts: RobotParts, geom_names: dict[str, list[str]], sim) -> None:
    """Robot against robot exactly as the planner checks it: every pair of robot bodies is excluded from MuJoCo's
    own collision filter, and each geometry pair of the planner's collision model (the SRDF's disabled pairs
    removed) is an explicit ``<pair>`` (a pair of bodies mixes checked and unchecked geometry pairs: Baxter's
    finger tip against the other hand's wrist is checked, the finger's base against its own gripper is not)."""
    joint_of = [obj.parentJoint for obj in geometry.geometryObjects]
    with_geometry = sorted(set(joint_of))
    for a_index, a in enumerate(with_geometry):
        for b in with_geometry[a_index + 1:]:
            spec.add_exclude(bodyname1=parts.bodies[a], bodyname2=parts.bodies[b])
    objects = geometry.geometryObjects
    mu = float(sim.friction)
    for pair in geometry.collisionPairs:
        for g1 in geom_names[objects[pair.first].name]:
            for g2 in geom_names[objects[pair.second].name]:
                spec.add_pair(geomname1=g1, geomname2=g2, condim=3, solref=[sim.solref, 1.0], solimp=sim.solimp(),
                              friction=[mu, mu, 2.0 / 3.0 * mu * sim.patch_radius, 1e-4, 1e-4])
        parts.self_pairs += 1


def _add_mimics(spec, robot: Robot) -> None:
    """A joint equality per URDF ``<mimic>`` between two joints of the model."""
    import mujoco

    names = set(robot.joint_names())
    for joint in ET.parse(robot.spec.urdf).getroot().iter("joint"):
        mimic = joint.find("mimic")
        if mimic is None or joint.get("name") not in names or mimic.get("joint") not in names:
            continue
        offset, multiplier = float(mimic.get("offset", 0.0)), float(mimic.get("multiplier", 1.0))
        spec.add_equality(type=mujoco.mjtEq.mjEQ_JOINT, name1=joint.get("name"), name2=mimic.get("joint"),
                          data=[offset, multiplier] + [0.0] * 10)

"""The cell as one MuJoCo model: the robot (:mod:`.robot_model`), the fixtures (static convex pieces), the part (a
free body of convex pieces with the plan's mass and centre of mass), contact and solver settings.

Contacts: every geom has the run's Coulomb friction (MuJoCo takes the larger of a pair's, so the pair has it),
torsional friction ``2/3 mu r`` of a pad patch of radius ``r`` (condim 4 on the part), an elliptic friction cone
with ``impratio`` 10, stiff contacts (``solref`` time constant, critically damped), a high impedance (``solimp``
0.99 to 0.999: at MuJoCo's default 0.9 to 0.95 a tenth of every friction force is regularized away and a part held
by friction creeps, docs/simulate.md) and ``noslip`` iterations (MuJoCo's soft contacts otherwise let a squeezed
part creep); the implicit-in-velocity integrator
(``implicitfast``) keeps the servos' damping stable at 1 ms steps.
"""

from __future__ import annotations

from dataclasses import dataclass

import numpy as np
import trimesh

from ..io.meshes import check_readable_file
from ..robot.model import Robot
from .decompose import convex_pieces
from .controller import add_servos
from .robot_model import RobotParts, add_robot
from .settings import SimParams
from .shapes import add_pieces

PART = "part"


@dataclass
class World:
    """The compiled model and what the replay needs to read it: the robot's parts, the fixture and part geoms."""

    model: object
    robot: RobotParts | None   # None: a cell without a robot (build_rest_world)
    fixture_geoms: list[str]
    part_geoms: list[str]
    part_volume_ratio: float   # the convex pieces' total volume over the part mesh's


def load_part_mesh(path, scale: float) -> trimesh.Trimesh:
    mesh = trimesh.load(check_readable_file(path, "the plan's object mesh"), force="mesh", process=True)
    mesh.apply_scale(scale)
    return mesh


def build_world(robot: Robot, fixtures, part_mesh: trimesh.Trimesh, mass: float, com: np.ndarray,
                sim: SimParams) -> World:
    """Compile the cell for one run's parameters; ``fixtures`` are the plan's (name, mesh, scale, pose)."""
    spec = _spec(sim)
    parts = add_robot(spec, robot, sim, decompose_meshes=True)
    add_servos(spec, robot, sim)
    meshes = []
    for fx in fixtures:
        mesh = trimesh.load(check_readable_file(fx.mesh, f"fixture {fx.name!r} mesh"), force="mesh", process=True)
        mesh.apply_scale(fx.scale)
        meshes.append((fx.name, mesh, fx.T_world_fixture))
    return _finish(spec, parts, meshes, part_mesh, mass, com, sim)


def build_rest_world(fixtures, part_mesh: trimesh.Trimesh, mass: float, com: np.ndarray,
                     sim: SimParams) -> World:
    """The cell without a robot: ``fixtures`` (name, trimesh in its frame, ``T_world_fixture`` (4, 4)) as static
    convex pieces and the part as a free body, with the contacts and solver of :func:`build_world` (a placement
    released at rest, tests/test_place_settle.py)."""
    return _finish(_spec(sim), None, fixtures, part_mesh, mass, com, sim)


def _spec(sim: SimParams):
    import mujoco

    spec = mujoco.MjSpec()
    spec.modelname = "dualarm_simulate"
    spec.compiler.inertiafromgeom = mujoco.mjtInertiaFromGeom.mjINERTIAFROMGEOM_FALSE
    spec.compiler.degree = False   # joint ranges in radians, as the URDF gives them
    _options(spec, sim)
    spec.worldbody.add_light(pos=[0.6, 0.0, 2.5], dir=[0.0, 0.0, -1.0], diffuse=[0.7, 0.7, 0.7])
    return spec


def _finish(spec, parts: RobotParts | None, fixtures, part_mesh: trimesh.Trimesh, mass: float, com: np.ndarray,
            sim: SimParams) -> World:
    """Add the fixtures ((name, mesh, T_world_fixture)) and the part to ``spec``, set every geom's contact, compile."""
    fixture_geoms = []
    for name, mesh, T_world_fixture in fixtures:
        pieces = convex_pieces(mesh.vertices, mesh.faces)
        fixture_geoms += add_pieces(spec, spec.worldbody, f"fixture:{name}", pieces, T_world_fixture,
                                    rgba=[0.72, 0.6, 0.45, 1.0])
    body = spec.worldbody.add_body(name=PART)
    body.add_freejoint(name=PART)
    pieces = convex_pieces(part_mesh.vertices, part_mesh.faces)
    part_geoms = add_pieces(spec, body, PART, pieces, np.eye(4), condim=4, rgba=[0.95, 0.45, 0.1, 1.0])
    body.mass, body.ipos = float(mass), np.asarray(com, float)
    body.fullinertia = _part_inertia(part_mesh, mass, com)
    body.explicitinertial = True
    for geom in spec.geoms:
        mu = float(sim.friction)
        geom.friction = [mu, 2.0 / 3.0 * mu * sim.patch_radius, 0.0001]
        geom.solref = [sim.solref, 1.0]
        geom.solimp = sim.solimp()
    model = spec.compile()
    hulls = sum(trimesh.convex.convex_hull(p).volume for p in pieces)
    return World(model=model, robot=parts, fixture_geoms=fixture_geoms, part_geoms=part_geoms,
                 part_volume_ratio=float(hulls / max(abs(part_mesh.volume), 1e-12)))


def _options(spec, sim: SimParams) -> None:
    import mujoco

    opt = spec.option
    opt.timestep = sim.timestep
    opt.integrator = mujoco.mjtIntegrator.mjINT_IMPLICITFAST
    opt.cone = mujoco.mjtCone.mjCONE_ELLIPTIC
    opt.impratio = 10.0
    opt.noslip_iterations = int(sim.noslip_iterations)
    opt.disableflags |= int(mujoco.mjtDisableBit.mjDSBL_FILTERPARENT)


def _part_inertia(mesh: trimesh.Trimesh, mass: float, com: np.ndarray) -> np.ndarray:
    """The part's inertia about its centre of mass (6,: xx yy zz xy xz yz), the mesh's (uniform density) scaled to
    the plan's mass; the convex hull's when the mesh is not watertight."""
    solid = mesh if mesh.is_watertight else mesh.convex_hull
    inertia = np.asarray(solid.moment_inertia, float) * (mass / max(solid.mass, 1e-12))
    return inertia[[0, 1, 2, 0, 0, 1], [0, 1, 2, 1, 2, 2]]


def robot_dofs(model, joint_names) -> tuple[np.ndarray, np.ndarray]:
    """qpos and dof addresses (n,) of the plan's joints, in the plan's column order."""
    import mujoco

    ids = [mujoco.mj_name2id(model, mujoco.mjtObj.mjOBJ_JOINT, n) for n in joint_names]
    return np.array([model.jnt_qposadr[i] for i in ids]), np.array([model.jnt_dofadr[i] for i in ids])




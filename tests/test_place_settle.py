"""Every plan-place answer stays where it is when released in physics (issue 24, item 3).

The judge is MuJoCo with ``dualarm simulate``'s set-up (dualarm_cli/simulate/rest.py: the fixture and the part
decomposed by coacd, friction 0.5, 1 ms steps, noslip), not the planner's contact model: each answer on the shipped
fixtures is released at rest at its pose and must move its centre of mass less than 2 mm and turn less than 2 deg
in 1 s. The carton of the issue (4 x 4 x 14 cm) near the bottom of the shipped V-groove: before the contact model
told a valley (a concave crease) from a rim, 8 of its 50 answers leaned with a corner in the groove's bottom, held
there by a contact force pulling the carton into the other face, and fell 45 deg into the groove.
"""

from functools import lru_cache
from pathlib import Path

import numpy as np
import pytest
import trimesh

from dualarm_cli.builder import build_environment_database
from dualarm_cli.db.hdf5 import Database
from dualarm_cli.geometry.clusters import cluster_mesh
from dualarm_cli.io.meshes import load_mesh
from dualarm_cli.params import MeshParams
from dualarm_cli.placement.planner import NoSolution, plan_place
from conftest import OBJECTS

pytest.importorskip("mujoco")
pytest.importorskip("coacd")

MM, DEG = 2.0, 2.0   # how far a released answer may move (its centre of mass) and turn in a second

# (fixture, part, point in the fixture's frame, --top)
CASES = [
    ("table", "l_bracket", (0.0, 0.0, 0.0), 5),
    ("table", "bar", (0.0, 0.0, 0.0), 5),
    ("tray", "l_bracket", (0.03, 0.02, 0.01), 5),
    ("tray", "bar", (0.03, 0.02, 0.01), 5),
    ("v_groove", "bar", (0.0, 0.0, 0.02), 5),
    ("v_groove", "hex_prism", (0.0, 0.0, 0.02), 5),
    ("slot_holder", "bar", (0.0, 0.0, 0.01), 5),
    ("shelf", "l_bracket", (0.077, 0.0, 0.1), 5),
    ("shelf", "bar", (0.077, 0.0, 0.1), 5),
    ("cup_holder", "peg", (0.0, 0.0, 0.01), 5),
    ("barrier", "l_bracket", (0.0, 0.0, 0.12), 5),
    ("barrier", "bar", (0.0, 0.0, 0.12), 5),
]


def placement_db(path: Path) -> Database:
    """The part of ``path`` as plan-place reads it (mesh, mass at the default density, clusters; no grasps)."""
    mesh = load_mesh(path)
    mass = float(mesh.source.volume * MeshParams().default_density)
    clusters = cluster_mesh(mesh.vertices, mesh.faces, "object", hull_vertices=mesh.hull.vertices)
    return Database(kind="object", attrs={}, mesh=mesh.but(mass=mass, source=None), clusters=clusters)


@lru_cache(maxsize=None)
def part_db(name: str) -> Database:
    return placement_db(OBJECTS / f"{name}.stl")


@lru_cache(maxsize=None)
def fixture_db(name: str, path: Path | None = None) -> Database:
    return build_environment_database(load_mesh(path or OBJECTS / "fixtures" / f"{name}.stl", max_extent=10.0))


def released(obj: Database, env: Database, placements) -> list[tuple[float, float]]:
    """(mm, deg) each placement moved in 1 s of MuJoCo, the environment at the world's origin."""
    from dualarm_cli.simulate.rest import settle

    fixture = [("environment", trimesh.Trimesh(env.mesh.vertices, env.mesh.faces, process=False), np.eye(4))]
    part = trimesh.Trimesh(obj.mesh.vertices, obj.mesh.faces, process=False)
    out = []
    for p in placements:
        s = settle(fixture, part, obj.mesh.mass, obj.mesh.com, p.T_world_object, friction=0.5, seconds=1.0)
        out.append((s.mm, s.deg))
    return out


# hex_prism-on-v_groove is the sharp case: answer 4 stands on its end on one groove face, a long edge along the
# other, its centre 4.5 mm to the side of the corner in the groove's bottom, so only friction on the end face keeps
# it from turning about that corner. At MuJoCo's default impedance (solimp 0.9 to 0.95) it crept 1.0 mm and 3.3 deg
# in 1 s: MuJoCo regularizes each contact by (1 - d)/d of its effective mass (0.05 to 0.11 at d = 0.9 to 0.95), and
# a regularized friction force lets the contact slip below its friction limit. At the world's 0.99 to 0.999 it stays
# (0.02 mm, 0.07 deg; the sweep is in docs/simulate.md).
@pytest.mark.parametrize("fixture,part,point,top", CASES, ids=[f"{c[1]}-on-{c[0]}" for c in CASES])
def test_every_answer_on_the_shipped_fixtures_stays_at_rest(fixture, part, point, top):
    obj, env = part_db(part), fixture_db(fixture)
    try:
        result = plan_place(obj, env, np.eye(4), np.array(point), top=top, radius=0.1)
    except NoSolution:
        pytest.skip(f"no placement of {part} near {point} on {fixture}")
    moved = [(i, round(mm, 2), round(deg, 2)) for i, (mm, deg) in enumerate(released(obj, env, result.placements))
             if mm > MM or deg > DEG]
    assert not moved, moved


@pytest.fixture(scope="module")
def carton_answers(tmp_path_factory):
    path = tmp_path_factory.mktemp("carton") / "carton.stl"
    trimesh.creation.box([0.04, 0.04, 0.14]).export(path)
    obj, env = placement_db(path), fixture_db("v_groove")
    return obj, env, plan_place(obj, env, np.eye(4), np.array([0.0, 0.0, 0.021]), top=50, radius=0.1)


def test_carton_in_the_v_groove_every_answer_stays_and_the_lying_one_is_first(carton_answers):
    obj, env, result = carton_answers
    assert len(result.placements) >= 40
    assert result.placements[0].stability_margin > 0.02   # lying in the groove
    moved = [(i, mm, deg) for i, (mm, deg) in enumerate(released(obj, env, result.placements)) if mm > MM or deg > DEG]
    assert not moved, moved


def test_a_valley_pushes_along_each_face_of_the_groove(carton_answers):
    """The contact model at the V-groove's bottom, a concave crease: a carton edge or corner there is pushed along
    the groove faces' normals, never perpendicular to the two edges (which pulled it into the other face)."""
    from dualarm_cli.geometry.contact import Fixtures, Surface
    from dualarm_cli.params import ContactParams

    obj, env, result = carton_answers
    fixtures = Fixtures([Surface("v_groove", env.mesh.vertices, env.mesh.faces)], obj.mesh.vertices, obj.mesh.faces)
    faces = np.array([[0.0, -1.0, 1.0], [0.0, 1.0, 1.0]]) / np.sqrt(2.0)   # the groove's two faces (y > 0, y < 0)
    valley_points = 0
    for p in result.placements:
        contact = fixtures.contact(p.T_world_object, ContactParams())
        valley = np.abs(contact.points[:, 1]) < 1e-6
        valley_points += int(valley.sum())
        for n in contact.normals[valley]:
            assert np.min(np.linalg.norm(faces - n, axis=1)) < 1e-6, n   # one of the faces' normals, no other
    assert valley_points > 0


def block_on_a_slope(slope_deg: float, tilt_deg: float | None = None, mu: float = 0.5) -> tuple[float, float]:
    """(mm, deg) a 4 x 4 x 14 cm block moved in 1 s of the rest world, released on a 40 cm slab inclined
    ``slope_deg`` about x: lying along x; with ``tilt_deg`` standing on one edge of its end, tilted about x."""
    from dualarm_cli.simulate.rest import settle
    from scipy.spatial.transform import Rotation

    slab = trimesh.creation.box([0.4, 0.4, 0.02])
    block = trimesh.creation.box([0.14, 0.04, 0.04] if tilt_deg is None else [0.04, 0.04, 0.14])
    R_world_slab = Rotation.from_euler("x", slope_deg, degrees=True).as_matrix()
    T_world_slab = np.eye(4)
    T_world_slab[:3, :3] = R_world_slab
    R_slab_block = Rotation.from_euler("x", tilt_deg or 0.0, degrees=True).as_matrix()
    edge = np.array([0.0, -0.02, -0.02 if tilt_deg is None else -0.07])   # a bottom edge (its frame) on the slab
    T_world_block = np.eye(4)
    T_world_block[:3, :3] = R_world_slab @ R_slab_block
    T_world_block[:3, 3] = R_world_slab @ (np.array([0.0, 0.0, 0.01]) - R_slab_block @ edge)
    s = settle([("slab", slab, T_world_slab)], block, 0.2, np.zeros(3), T_world_block, friction=mu, seconds=1.0)
    return s.mm, s.deg


@pytest.mark.parametrize("offset", [-1.0, 1.0])
def test_a_block_on_a_slope_holds_below_the_friction_angle_and_slides_as_coulomb_says_above_it(offset):
    """Coulomb's law through the rest world: at friction 0.5 a block lying on a slope holds 1 deg below
    atan(0.5) = 26.57 deg and, 1 deg above it, slides ``g (sin - 0.5 cos) t^2 / 2`` = 96 mm in 1 s (within 10 %):
    the contacts' impedance (docs/simulate.md) neither lets a held part creep nor holds one that should slide."""
    slope = np.degrees(np.arctan(0.5)) + offset
    mm, deg = block_on_a_slope(slope)
    if offset < 0:
        assert mm < 0.05 and deg < 0.05, (mm, deg)
    else:
        theta = np.radians(slope)
        expected = 1000.0 * 0.5 * 9.81 * (np.sin(theta) - 0.5 * np.cos(theta))
        assert abs(mm - expected) < 0.1 * expected and deg < DEG, (mm, expected, deg)


def test_a_block_released_past_its_edge_falls():
    """A placement that really falls fails the check: the block standing on one edge of its end, tilted so that its
    centre of mass is 2 mm past that edge (a level slab), topples (81 mm, 72 deg in 1 s when measured)."""
    tilt = -np.degrees(np.arctan2(0.002, 0.07)) - np.degrees(np.arctan2(0.02, 0.07))   # the COM 2 mm beyond the edge
    mm, deg = block_on_a_slope(0.0, tilt_deg=tilt)
    assert deg > 10.0 and mm > MM, (mm, deg)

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


# a hex prism standing on its end on one groove face, a long edge along the other (answer 4 of 5, stability margin
# 2.1 mm): the LP's friction cones hold it (robustness 0.73), MuJoCo lets it creep about that edge, its end face
# spinning on the face (1.0 mm, 3.3 deg in 1 s, 2.3 mm and 7.6 deg in 2 s; still at friction 1.0). Why the two
# disagree (measured with dualarm_cli/simulate/rest.py's settle, friction 0.5, 1 s): the creep is a spin about the
# face's normal. The planner's model resists it with a Coulomb cone at each corner of the end face's contact polygon,
# lever arms up to the face's radius; MuJoCo resists it with a few contact points between convex pieces, each with
# the torsional friction of a 5 mm pad patch (SimParams.patch_radius). With that patch at 20 mm (about the end face's
# size) the prism stays (0.013 mm, 0.035 deg); stiffer contacts do not help (solref and time step halved: 4.5 mm,
# 15 deg), nor do more noslip iterations (50: unchanged). So it is MuJoCo's contact model for a face on a face, not a
# fault of the ranking; fixing it belongs to the simulation's contacts (the patch of a part's face), not to plan-place.
CREEPS = {("v_groove", "hex_prism")}


@pytest.mark.parametrize("fixture,part,point,top", [
    pytest.param(*case, marks=pytest.mark.xfail(strict=True, reason="creeps in MuJoCo (see CREEPS)"))
    if case[:2] in CREEPS else case for case in CASES], ids=[f"{c[1]}-on-{c[0]}" for c in CASES])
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

"""plan-place ranks ties by robustness: a 4 x 4 x 14 cm carton near a V-groove's bottom (issue 24, item 3).

The carton lying in the groove (its centre of mass over its two contact faces) and the carton leaning on
the groove's rim (centre of mass outside the contacts) are at the same distance from the point; the one
lying in the groove comes first. Within every tie the stability margins do not increase, and at equal
margins the centres of mass do not rise. The rim's contacts push along the carton's face normal (45 deg),
not along the groove top's vertical normal.
"""

import json

import numpy as np
import pytest
import trimesh

from conftest import OBJECTS


@pytest.fixture(scope="module")
def carton_and_groove(tmp_path_factory, small_params):
    from conftest import run_cli

    out = tmp_path_factory.mktemp("ranking")
    trimesh.creation.box([0.04, 0.04, 0.14]).export(out / "carton.stl")
    obj, env = out / "carton.h5", out / "v_groove.h5"
    assert run_cli("build-db", "--object", out / "carton.stl", "--out", obj, "--params", small_params,
                   "--workers", "1").returncode == 0
    assert run_cli("build-db", "--environment", OBJECTS / "fixtures" / "v_groove.stl", "--out", env).returncode == 0
    return obj, env


def test_ties_are_ranked_by_stability_margin_then_height(carton_and_groove, dualarm):
    obj, env = carton_and_groove
    r = dualarm("plan-place", "--object-db", obj, "--env-db", env, "--point", "0,0,0.021", "--top", "12",
                "--time-limit", "120")
    assert r.returncode == 0, r.stderr
    lines = [json.loads(line) for line in r.stdout.splitlines()]
    first = lines[0]
    assert first["stability_margin"] > 0.02, first        # lying in the groove: 28 mm inside its contacts
    com = np.array(trimesh.creation.box([0.04, 0.04, 0.14]).center_mass)
    key = []
    for line in lines:
        T = trimesh.transformations.quaternion_matrix(np.roll(line["pose"]["quat_xyzw"], 1))
        key.append((line["distance"], -line["stability_margin"], (T[:3, :3] @ com)[2] + line["pose"]["xyz"][2]))
    assert key == sorted(key, key=lambda k: (k[0], round(k[1], 6), round(k[2], 6)))
    ties = [k for k in key if k[0] == key[0][0]]
    assert len(ties) >= 2 and ties[-1][1] > ties[0][1]     # the first tie holds the rim-leaning ones too, last


def test_a_rim_pushes_along_the_face_it_touches():
    """The carton leaning 45 deg against the top edge of a step: the edge's contacts push along the carton's
    face normal, the floor's along +z (geometry layer, the Fixtures of plan-place)."""
    from dualarm_cli.geometry.contact import Fixtures, Surface
    from dualarm_cli.params import ContactParams

    step = trimesh.creation.box([0.1, 0.1, 0.05])
    step.apply_translation([0, 0, -0.025])   # top at z = 0, rim along x at y = +0.05
    carton = trimesh.creation.box([0.04, 0.04, 0.14])
    fixtures = Fixtures([Surface("step", step.vertices, step.faces)], carton.vertices, carton.faces)
    T = trimesh.transformations.rotation_matrix(np.pi / 4, [1, 0, 0])  # long axis along (0, -1, 1) / sqrt 2
    face = T[:3, :3] @ [0, -1.0, 0]                                      # a long face's normal: (0, -1, -1) / sqrt 2
    rim = np.array([0.0, 0.05, 0.0])
    T[:3, 3] = rim - face * 0.02    # that face's middle line on the rim: the step's top and side are outside it
    contact = fixtures.contact(T, ContactParams())
    assert abs(contact.gap) <= 2e-7, contact.gap   # the prism over a triangle is widened by 1e-7 m
    at_rim = np.abs(contact.points[:, 1] - 0.05) < 1e-6
    assert at_rim.any()
    assert np.allclose(contact.normals[at_rim], -face, atol=1e-9), contact.normals[at_rim]

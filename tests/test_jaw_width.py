"""A planar grasp's stored width is where the pads stop on the mesh (issue 24, item 6).

The part: a 3 x 3 x 6 cm block whose two x faces bulge by 1.5 mm (a sphere of radius 0.3 m), so each x face is a
planar cluster whose fitted plane lies inside the real surface. The judge, apart from the planner's code: a dense
sample of the surface (trimesh) against the pads (cylinders) placed at the stored width: no sample is inside a pad by
more than 0.05 mm, and each pad comes within 0.05 mm of a sample, so the width is the mesh's extent between the pads.
"""

from pathlib import Path

import numpy as np
import pytest
import trimesh

from dualarm_cli.geometry.clusters import cluster_mesh
from dualarm_cli.grasping.candidates import PLANAR, plan_grasps
from dualarm_cli.io.meshes import load_mesh
from dualarm_cli.params import GraspParams

TOL = 5e-5   # m


def bulging_block(path: Path, radius: float = 0.3, bulge: float = 0.0015, subdivisions: int = 3) -> Path:
    block = trimesh.creation.box([0.03, 0.03, 0.06])
    for _ in range(subdivisions):
        block = block.subdivide()
    v = block.vertices.copy()
    for s in (1.0, -1.0):
        face = np.isclose(v[:, 0], s * 0.015)
        sag = radius - np.sqrt(radius ** 2 - v[face, 1] ** 2 - v[face, 2] ** 2)
        v[face, 0] = s * (0.015 + bulge - sag)
    block.vertices = v
    block.export(path)
    return path


@pytest.fixture(scope="module", params=[3, 5], ids=["768 faces", "12288 faces"])
def grasped(tmp_path_factory, request):
    """The block's grasps, on 768 faces and on 12,288 (vertices 0.9 mm apart: a pad's contact line falls between
    them, where vertices alone let a cylinder pad sink 0.11 mm into the bulge)."""
    from dualarm_cli.io.robotfile import load_robot_spec
    from dualarm_cli.robot.hand import load_hand
    from dualarm_cli.robot.model import load_robot

    part = load_mesh(bulging_block(tmp_path_factory.mktemp("jaw") / "bulge.stl", subdivisions=request.param))
    clusters = cluster_mesh(part.vertices, part.faces, "object", hull_vertices=part.hull.vertices)
    hand = load_hand(load_robot(load_robot_spec("baxter")), "right")
    grasps = plan_grasps(part, clusters, hand, GraspParams(max_grasps=100))
    return part, hand, grasps


def pad_gaps(part, hand, grasps, widths):
    """(N, 2): per grasp and pad, the smallest gap (m, negative: inside) of a dense surface sample to the pad's
    cylinder over its length."""
    mesh = trimesh.Trimesh(part.vertices, part.faces, process=False)
    samples, _ = trimesh.sample.sample_surface(mesh, 400_000, seed=1)
    samples = np.vstack([samples, mesh.vertices])
    shapes = hand.placements(widths)
    out = np.empty((grasps.count, 2))
    for k in range(grasps.count):
        for j, pad in enumerate(hand.pads):
            shape = hand.shapes[pad]
            assert shape.kind == "cylinder"
            T = grasps.T_object_tool[k] @ shapes[k, pad]
            local = (samples - T[:3, 3]) @ T[:3, :3]
            along = np.abs(local[:, 2]) <= shape.size[1]
            out[k, j] = np.min(np.hypot(local[along, 0], local[along, 1])) - shape.size[0]
    return out


def test_planar_widths_on_a_curved_part_touch_the_mesh_without_penetrating(grasped):
    part, hand, grasps = grasped
    planar = grasps.take(grasps.source == PLANAR)
    across_x = planar.take(np.abs(planar.T_object_tool[:, :3, :3] @ hand.closing_axis)[:, 0] > 0.99)
    assert across_x.count >= 10                     # grasps across the bulging faces
    assert np.all(across_x.width > 0.03 + 2e-4)     # wider than the block's plane-to-plane 3 cm
    gaps = pad_gaps(part, hand, across_x, across_x.width)
    assert gaps.min() >= -TOL, gaps.min()           # no pad inside the part
    assert gaps.max() <= TOL, gaps.max()            # both pads touch it: the width is the mesh's extent
    contacts_apart = np.einsum("nj,nj->n", across_x.contacts[:, 0] - across_x.contacts[:, 1],
                               across_x.T_object_tool[:, :3, :3] @ hand.closing_axis)
    assert np.allclose(contacts_apart, across_x.width, atol=1e-9)


def test_the_clusters_planes_alone_would_close_the_pads_into_the_part(grasped):
    """The fitted planes' distance (the width before it was measured on the mesh) is short for grasps over a
    cluster's middle (its plane lies inside the bulge there), and puts the pads inside the part: the test above
    can fail. (Near a cluster's rim the plane lies outside the surface and the measured width is the shorter.)"""
    part, hand, grasps = grasped
    planar = grasps.take(grasps.source == PLANAR)
    clusters = cluster_mesh(part.vertices, part.faces, "object", hull_vertices=part.hull.vertices)
    plane_width = clusters.offset[planar.clusters[:, 0]] + clusters.offset[planar.clusters[:, 1]]
    short = plane_width < planar.width - 1e-4
    assert short.sum() >= 3
    gaps = pad_gaps(part, hand, planar.take(short), plane_width[short])
    assert np.all(gaps.min(axis=1) < -5e-5)


def test_the_faces_looked_at_give_the_stop_of_every_face(grasped):
    """The pruned search (a first stop near the contact, then only the faces that can beat it) stops each pad where
    laying the pad over every face of the mesh does."""
    from dualarm_cli.grasping import jaw

    part, hand, grasps = grasped
    face, surface = jaw.pad_face(hand), jaw._Surface(part.vertices, part.faces)
    lateral = np.cross(hand.closing_axis, hand.approach_axis)
    every = part.vertices[part.faces]
    for k in np.flatnonzero(grasps.source == PLANAR):
        R, origin = grasps.T_object_tool[k, :3, :3], grasps.T_object_tool[k, :3, 3]
        axes = np.stack([R @ hand.approach_axis, R @ lateral, R @ hand.closing_axis])
        middle = float(grasps.contacts[k].mean(axis=0) @ axes[2])
        for j, side in ((0, 1.0), (1, -1.0)):
            pruned = surface.stop(face, origin, axes, side, middle, grasps.contacts[k, j])
            assert pruned == jaw._stop(every, face, origin, axes, side, middle), (k, side)

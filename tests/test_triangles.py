"""Point-triangle distances against dense sampling; resting contacts of a box on a slab."""

import numpy as np
import trimesh

from dualarm_cli.geometry.triangles import closest_points, resting_contacts


def test_distances_match_dense_sampling_from_below():
    rng = np.random.default_rng(0)
    triangles = rng.normal(size=(15, 3, 3))
    points = rng.normal(size=(40, 3)) * 2
    d, index = closest_points(points, triangles)
    uv = rng.uniform(size=(100_000, 2))
    flip = uv.sum(axis=1) > 1
    uv[flip] = 1 - uv[flip]
    sampled = np.full(len(points), np.inf)
    for t in triangles:
        surface = t[0] + uv[:, :1] * (t[1] - t[0]) + uv[:, 1:] * (t[2] - t[0])
        sampled = np.minimum(sampled, np.linalg.norm(points[:, None] - surface[None], axis=2).min(axis=1))
    assert np.all(d <= sampled + 1e-12)          # exact distance is never above a sampled one
    assert np.all(sampled - d < 0.02)            # and the samples come close to it
    on = triangles[index[:5]].mean(axis=1)       # centroids lie on their triangles
    assert np.allclose(closest_points(on, triangles)[0], 0.0, atol=1e-12)


def test_a_box_resting_on_a_slab_touches_at_its_four_bottom_corners():
    box = trimesh.creation.box((0.04, 0.02, 0.06))
    slab = trimesh.creation.box((1.0, 1.0, 0.1))
    lifted = box.vertices + [0.1, 0.2, 0.05 + 0.03 + 2e-4]      # 0.2 mm above the slab's top
    points, normals = resting_contacts(lifted, box.faces, [(slab.vertices, slab.faces)], 1e-3)
    assert len(points) == 4
    assert np.allclose(points[:, 2], 0.05 + 2e-4) and np.allclose(normals, [0, 0, 1])
    higher = box.vertices + [0.1, 0.2, 0.05 + 0.03 + 2e-3]
    assert len(resting_contacts(higher, box.faces, [(slab.vertices, slab.faces)], 1e-3)[0]) == 0

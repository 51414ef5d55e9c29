"""The committed parts and fixtures: closed outward solids, graspable sizes, frames, fits, reproducibility."""

import subprocess
import sys
from pathlib import Path

import numpy as np
import pytest
import trimesh
from conftest import OBJECTS

GRASPABLE = ["l_bracket", "t_part", "bar", "square_bar", "hex_prism", "peg", "notched_block"]
FIXTURES = ["table", "tray", "v_groove", "slot_holder", "shelf", "cup_holder", "barrier"]
ALL_FILES = [OBJECTS / f"{n}.stl" for n in GRASPABLE + ["wide_block"]] + \
            [OBJECTS / "fixtures" / f"{n}.stl" for n in FIXTURES]
JAW_SPAN = (0.020, 0.045)   # both Baxter hands open over this range (right 6.5..48 mm, left 16..57.7 mm)


def load(path: Path) -> trimesh.Trimesh:
    return trimesh.load(str(path), force="mesh")


def part(name: str) -> trimesh.Trimesh:
    return load(OBJECTS / f"{name}.stl")


def fixture(name: str) -> trimesh.Trimesh:
    return load(OBJECTS / "fixtures" / f"{name}.stl")


def widths(mesh: trimesh.Trimesh, directions: np.ndarray) -> np.ndarray:
    """Width (m) of the mesh along each unit direction ``(D, 3)``."""
    proj = mesh.vertices @ directions.T
    return proj.max(axis=0) - proj.min(axis=0)


@pytest.mark.parametrize("path", ALL_FILES, ids=lambda p: p.stem)
def test_mesh_is_closed_outward_and_non_degenerate(path):
    raw = trimesh.load(str(path), force="mesh", process=False)
    mesh = load(path)
    assert len(mesh.faces) == len(raw.faces)      # processing dropped no degenerate or duplicate face
    assert mesh.is_watertight and mesh.is_winding_consistent
    assert mesh.volume > 0                          # consistent winding + positive volume = outward normals
    assert mesh.area_faces.min() > 1e-8
    assert 0.005 < mesh.extents.max() < 2.0         # metres, not millimetres


@pytest.mark.parametrize("name", GRASPABLE)
def test_graspable_part_has_opposite_parallel_faces_within_both_jaw_ranges(name):
    mesh = part(name)
    n = mesh.face_normals
    offsets = np.einsum("ij,ij->i", n, mesh.triangles_center)
    hull_width = widths(mesh, n)
    support = (mesh.vertices @ n.T).max(axis=0)
    on_support = np.isclose(offsets, support, atol=1e-7)   # the face touches the hull's support plane
    spans = []
    for i in np.flatnonzero(on_support):
        opposite = on_support & (n @ n[i] < -1 + 1e-9)
        if opposite.any():
            spans.append(hull_width[i])
    assert spans, f"{name}: no pair of opposite parallel faces on its hull"
    assert any(JAW_SPAN[0] <= s <= JAW_SPAN[1] for s in spans), f"{name}: face pairs {sorted(set(np.round(spans, 4)))}"
    assert mesh.extents.max() <= 0.12 + 1e-9


def test_wide_block_is_wider_than_either_jaw_in_every_direction():
    mesh = part("wide_block")
    hull = mesh.convex_hull
    assert widths(hull, hull.face_normals).min() > 0.06
    # and a graspable part is not: the same measure finds its narrow direction
    peg_hull = part("peg").convex_hull
    assert widths(peg_hull, peg_hull.face_normals).min() < 0.045


@pytest.mark.parametrize("name", FIXTURES)
def test_fixture_frame_convention(name):
    lo, hi = fixture(name).bounds
    np.testing.assert_allclose((lo[:2] + hi[:2]) / 2, 0.0, atol=1e-9)   # centred in x and y
    if name == "table":
        assert hi[2] == pytest.approx(0.0, abs=1e-9) and lo[2] < 0
    else:
        assert lo[2] == pytest.approx(0.0, abs=1e-9) and hi[2] > 0


@pytest.mark.parametrize("name", GRASPABLE + ["wide_block"])
def test_part_frame_is_its_bounding_box_centre(name):
    lo, hi = part(name).bounds
    np.testing.assert_allclose((lo + hi) / 2, 0.0, atol=1e-9)


def test_generator_reproduces_committed_files_byte_for_byte(tmp_path):
    subprocess.run([sys.executable, str(OBJECTS / "make_objects.py"), str(tmp_path)], check=True,
                   capture_output=True)
    generated = sorted(p.relative_to(tmp_path) for p in tmp_path.rglob("*.stl"))
    committed = sorted(p.relative_to(OBJECTS) for p in OBJECTS.rglob("*.stl"))
    assert generated == committed
    for rel in committed:
        assert (tmp_path / rel).read_bytes() == (OBJECTS / rel).read_bytes(), rel


def groove_planes(block: trimesh.Trimesh):
    """The two groove faces' planes ``n . x = d`` (n out of the block, into the groove), in the yz plane."""
    n = block.face_normals
    slanted = np.abs(np.abs(n[:, 2]) - np.sqrt(0.5)) < 1e-6
    planes = {}
    for i in np.flatnonzero(slanted):
        key = int(np.sign(n[i, 1]))
        planes[key] = (n[i, 1:], float(n[i] @ block.triangles_center[i]))
    assert sorted(planes) == [-1, 1]
    return planes[1], planes[-1]


@pytest.mark.parametrize("name, yz_columns, turn", [("square_bar", [1, 2], np.pi / 4), ("hex_prism", [0, 1], 0.0)])
def test_prism_rests_in_v_groove_touching_both_faces(name, yz_columns, turn):
    """Drop the prism's cross-section into the groove: it must touch both faces inside the groove."""
    block = fixture("v_groove")
    (n1, d1), (n2, d2) = groove_planes(block)
    assert np.degrees(np.arccos(np.clip(-n1 @ n2, -1, 1))) == pytest.approx(90.0, abs=1e-4)   # float32 STL corners
    mesh = part(name)
    c, s = np.cos(turn), np.sin(turn)
    section = np.unique(np.round(mesh.vertices[:, yz_columns], 9), axis=0) @ np.array([[c, s], [-s, c]])
    # translation p with min_v n_i . (v + p) = d_i for both faces
    p = np.linalg.solve(np.array([n1, n2]), [d1 - (section @ n1).min(), d2 - (section @ n2).min()])
    top = block.bounds[1, 2]
    bottom = block.vertices[np.isclose(block.vertices[:, 1], 0), 2].min()   # the groove's apex line
    for n, d in ((n1, d1), (n2, d2)):
        gap = (section + p) @ n - d
        contacts = section[gap < 1e-6] + p
        assert len(contacts) >= 1
        assert np.all((contacts[:, 1] > bottom) & (contacts[:, 1] < top))   # on the face, below the rim
        if name == "square_bar":
            assert len(contacts) == 2    # a whole side lies flush on the face
    lengths = mesh.extents[[i for i in range(3) if i not in yz_columns]]
    assert lengths.max() <= block.extents[0]


def pocket(mesh: trimesh.Trimesh):
    """Floor height and floor-corner ``(k, 2)`` xy points of an open-top pocket (the lowest ring above z = 0)."""
    z_floor = mesh.vertices[mesh.vertices[:, 2] > 1e-9, 2].min()
    return z_floor, mesh.vertices[np.isclose(mesh.vertices[:, 2], z_floor), :2]


def test_bar_stands_in_slot_holder_with_a_few_mm_of_play():
    holder, bar = fixture("slot_holder"), part("bar")
    z_floor, corners = pocket(holder)
    slot = np.sort(corners.max(axis=0) - corners.min(axis=0))
    section = np.sort(bar.extents)[:2]           # the bar stands on its smallest face
    play = slot - section
    assert np.all((play >= 0.002) & (play <= 0.006)), play
    depth = holder.bounds[1, 2] - z_floor
    length = bar.extents.max()
    assert 0.3 * length <= depth <= length - 0.03   # held by the walls, and its top stays graspable


def test_peg_fits_cup_holder_with_a_few_mm_of_play():
    holder, peg = fixture("cup_holder"), part("peg")
    z_floor, ring = pocket(holder)
    ring = ring[np.argsort(np.arctan2(ring[:, 1], ring[:, 0]))]
    inscribed = np.linalg.norm((ring + np.roll(ring, 1, axis=0)) / 2, axis=1).min()   # the bore's flats
    peg_circumradius = np.linalg.norm(peg.vertices[:, :2], axis=1).max()
    play = inscribed - peg_circumradius
    assert 0.002 <= play <= 0.006, play
    depth = holder.bounds[1, 2] - z_floor
    assert 0.3 * peg.extents[2] <= depth <= peg.extents[2] - 0.03

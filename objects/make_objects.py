"""Generate the demo parts (objects/*.stl) and fixtures (objects/fixtures/*.stl).

    python objects/make_objects.py [OUT_DIR]     # default: the folder of this script

Deterministic: the same numpy build writes the same bytes. Every solid is a *loft*: a
stack of closed rings (polygons parallel to the xy plane, counter-clockwise seen from
+z, all with the same vertex count) joined by quads, with a cap on the first and on the
last ring. A prism is a loft of two equal rings; a tray or a cup is a loft that goes up
the outside, across the rim and down the inside to the floor of the cavity. Caps are
triangulated by ear clipping, so no extrusion or boolean package is needed. Units are
metres; see docs/objects.md for what each mesh is for and the frame conventions.
"""

from __future__ import annotations

import struct
import sys
from pathlib import Path
from typing import NamedTuple

import numpy as np
import trimesh

CUP_SEGMENTS = 32


class Solid(NamedTuple):
    """A closed triangle mesh: ``vertices`` (V, 3) float64 in metres, ``faces`` (F, 3) int64, outward winding."""

    vertices: np.ndarray
    faces: np.ndarray


def _cross2(a: np.ndarray, b: np.ndarray) -> float:
    return float(a[0] * b[1] - a[1] * b[0])


def triangulate(polygon: np.ndarray) -> list[tuple[int, int, int]]:
    """Ear-clipping triangulation of a simple counter-clockwise polygon ``(n, 2)`` without collinear vertices."""
    remaining = list(range(len(polygon)))
    triangles = []
    while len(remaining) > 3:
        for k, cur in enumerate(remaining):
            prev, nxt = remaining[k - 1], remaining[(k + 1) % len(remaining)]
            a, b, c = polygon[prev], polygon[cur], polygon[nxt]
            if _cross2(b - a, c - b) <= 0:
                continue  # reflex corner: not an ear
            others = [polygon[i] for i in remaining if i not in (prev, cur, nxt)]
            if any(_cross2(b - a, p - a) >= 0 and _cross2(c - b, p - b) >= 0 and _cross2(a - c, p - c) >= 0
                   for p in others):
                continue  # another vertex lies in or on the candidate ear
            triangles.append((prev, cur, nxt))
            del remaining[k]
            break
        else:
            raise ValueError("polygon is not simple and counter-clockwise")
    triangles.append(tuple(remaining))
    return triangles


def loft(rings: list[np.ndarray], heights: list[float]) -> Solid:
    """The solid bounded by rings ``(n, 2)`` at ``heights`` (m), joined in order and capped at both ends.

    The first cap faces -z and the last +z, so the rings must trace the solid's cross
    section (radius against height) with the material on the same side throughout, as
    in a lathe profile: up the outside wall, then inward, then down an inner wall.
    """
    n = len(rings[0])
    vertices = np.vstack([np.column_stack([ring, np.full(n, z)]) for ring, z in zip(rings, heights)])
    faces = []
    for i in range(len(rings) - 1):
        for j in range(n):
            a, b = i * n + j, i * n + (j + 1) % n
            c, d = b + n, a + n
            faces += [(a, b, c), (a, c, d)]
    last = (len(rings) - 1) * n
    faces += [(c, b, a) for a, b, c in triangulate(rings[0])]
    faces += [(last + a, last + b, last + c) for a, b, c in triangulate(rings[-1])]
    return Solid(vertices, np.array(faces, dtype=np.int64))


def prism(polygon: np.ndarray, length: float) -> Solid:
    """A counter-clockwise polygon ``(n, 2)`` in the xy plane extruded from z = 0 to z = ``length``."""
    return loft([polygon, polygon], [0.0, length])


def rectangle(size_x: float, size_y: float) -> np.ndarray:
    """Counter-clockwise corners ``(4, 2)`` of a rectangle centred on the origin."""
    hx, hy = size_x / 2, size_y / 2
    return np.array([[-hx, -hy], [hx, -hy], [hx, hy], [-hx, hy]])


def regular_polygon(circumradius: float, sides: int, phase: float = 0.0) -> np.ndarray:
    """Counter-clockwise corners ``(sides, 2)`` of a regular polygon centred on the origin."""
    angles = phase + 2 * np.pi * np.arange(sides) / sides
    return circumradius * np.column_stack([np.cos(angles), np.sin(angles)])


def box(size: tuple[float, float, float]) -> Solid:
    return prism(rectangle(size[0], size[1]), size[2])


def pocket_block(outer: tuple[float, float, float], inner: tuple[float, float], floor: float) -> Solid:
    """A block ``outer`` (x, y, z sizes) with an open-top rectangular pocket ``inner`` (x, y) down to ``floor``."""
    out_ring, in_ring = rectangle(outer[0], outer[1]), rectangle(*inner)
    return loft([out_ring, out_ring, in_ring, in_ring], [0.0, outer[2], outer[2], floor])


def cup(outer_radius: float, inner_radius: float, height: float, floor: float) -> Solid:
    """A tessellated cup: a cylinder with a cylindrical bore from the top down to ``floor``."""
    out_ring = regular_polygon(outer_radius, CUP_SEGMENTS)
    in_ring = regular_polygon(inner_radius, CUP_SEGMENTS)
    return loft([out_ring, out_ring, in_ring, in_ring], [0.0, height, height, floor])


def side_profile(polygon_xz: np.ndarray, depth: float) -> Solid:
    """A counter-clockwise polygon drawn in the xz plane (seen from -y), extruded ``depth`` along y."""
    solid = prism(polygon_xz, depth)
    R = np.array([[1.0, 0.0, 0.0], [0.0, 0.0, -1.0], [0.0, 1.0, 0.0]])  # (u, v, w) -> (u, -w, v), det +1
    return Solid(solid.vertices @ R.T, solid.faces)


def end_profile(polygon_yz: np.ndarray, length: float) -> Solid:
    """A counter-clockwise polygon drawn in the yz plane (seen from +x), extruded ``length`` along x."""
    solid = prism(polygon_yz, length)
    R = np.array([[0.0, 0.0, 1.0], [1.0, 0.0, 0.0], [0.0, 1.0, 0.0]])  # (u, v, w) -> (w, u, v), det +1
    return Solid(solid.vertices @ R.T, solid.faces)


def placed(solid: Solid, z_anchor: str) -> Solid:
    """``solid`` moved so its bounding box is centred in x and y, and in z per ``z_anchor``.

    ``"centre"``: bounding-box centre at the origin (parts); ``"bottom"``: bottom face at
    z = 0 (fixtures that stand on the table); ``"top"``: top face at z = 0 (the table).
    """
    lo, hi = solid.vertices.min(axis=0), solid.vertices.max(axis=0)
    shift = -(lo + hi) / 2
    shift[2] = {"centre": shift[2], "bottom": -lo[2], "top": -hi[2]}[z_anchor]
    return Solid(solid.vertices + shift, solid.faces)


def cm(points: list[tuple[float, float]]) -> np.ndarray:
    """Polygon corners given in centimetres, as metres ``(n, 2)``."""
    return np.array(points, dtype=float) / 100.0


# Peg and cup: the cup's bore (inscribed radius) leaves 3.5 mm of play around the peg.
PEG_RADIUS = 0.0125
CUP_INNER_RADIUS = 0.016

PARTS = {
    # L-profile 8 cm x 6 cm with 2 cm thick legs, 3 cm wide.
    "l_bracket": side_profile(cm([(0, 0), (8, 0), (8, 2), (2, 2), (2, 6), (0, 6)]), 0.03),
    # T-profile: 9 x 2.5 cm top bar on a 2.5 cm wide stem, 8.5 cm tall overall, 3 cm wide.
    "t_part": side_profile(cm([(-1.25, 0), (1.25, 0), (1.25, 6), (4.5, 6), (4.5, 8.5), (-4.5, 8.5),
                               (-4.5, 6), (-1.25, 6)]), 0.03),
    "bar": box((0.10, 0.04, 0.02)),
    "square_bar": box((0.10, 0.025, 0.025)),
    # 3 cm across flats (flats normal to +-y), 8 cm long along z.
    "hex_prism": prism(regular_polygon(0.015 / np.cos(np.pi / 6), 6), 0.08),
    # 32 facets, opposite facets parallel and 2.5 cm apart (circumradius slightly larger), 8 cm long.
    "peg": prism(regular_polygon(PEG_RADIUS / np.cos(np.pi / 32), 32, np.pi / 32), 0.08),
    # 8 x 4 x 3 cm block with a 2 cm wide, 1.5 cm deep notch across the middle of its top.
    "notched_block": side_profile(cm([(-4, 0), (4, 0), (4, 3), (1, 3), (1, 1.5), (-1, 1.5), (-1, 3),
                                      (-4, 3)]), 0.04),
    # Narrowest width 6.5 cm: wider than the left hand's 57.7 mm maximum opening.
    "wide_block": box((0.08, 0.07, 0.065)),
}

FIXTURES = {
    # 0.8 m deep (x) by 1.6 m wide (y), 4 cm slab, top face at z = 0.
    "table": box((0.80, 1.60, 0.04)),
    # Inner 20 x 15 cm; walls 1 cm thick rising 4 cm above the 1 cm floor.
    "tray": pocket_block((0.22, 0.17, 0.05), (0.20, 0.15), 0.01),
    # 15 cm long (x), 10 cm wide, 5 cm tall, with a 90-degree V-groove 3 cm deep along x.
    "v_groove": end_profile(cm([(-5, 0), (5, 0), (5, 5), (3, 5), (0, 2), (-3, 5), (-5, 5)]), 0.15),
    # 10 x 8 x 5 cm block with a 4.4 x 2.4 cm pocket 4 cm deep: the 4 x 2 cm bar stands in it.
    "slot_holder": pocket_block((0.10, 0.08, 0.05), (0.044, 0.024), 0.01),
    # 20 cm deep (x), 25 cm wide shelf top at 10 cm, with a 2 cm back wall at +x up to 25 cm.
    "shelf": side_profile(cm([(-10, 0), (10, 0), (10, 25), (8, 25), (8, 10), (-10, 10)]), 0.25),
    # Outer radius 2.6 cm, 5 cm tall, bore 4 cm deep of inscribed radius CUP_INNER_RADIUS.
    "cup_holder": cup(0.026, CUP_INNER_RADIUS / np.cos(np.pi / CUP_SEGMENTS), 0.05, 0.01),
    # 6 cm thick (x), 40 cm wide, 12 cm tall: a barrier a part carried 5 cm above the table meets (scenes/barrier.toml).
    "barrier": box((0.06, 0.40, 0.12)),
}


def checked(solid: Solid, name: str) -> Solid:
    """``solid`` after trimesh confirms it is a closed, outward, non-degenerate solid."""
    mesh = trimesh.Trimesh(solid.vertices, solid.faces, process=False)
    areas = mesh.area_faces
    if not (mesh.is_watertight and mesh.is_winding_consistent and mesh.volume > 0 and areas.min() > 1e-9):
        raise AssertionError(f"{name}: generated mesh is not a closed outward solid")
    return solid


def stl_bytes(solid: Solid) -> bytes:
    """Binary STL of a solid: 80-byte header, face count, then per face a normal and three float32 corners."""
    tri = solid.vertices[solid.faces]
    normals = np.cross(tri[:, 1] - tri[:, 0], tri[:, 2] - tri[:, 0])
    normals /= np.linalg.norm(normals, axis=1, keepdims=True)
    record = np.dtype([("normal", "<f4", 3), ("corners", "<f4", (3, 3)), ("attr", "<u2")])
    data = np.zeros(len(tri), dtype=record)
    data["normal"], data["corners"] = normals, tri
    header = b"dualarm objects/make_objects.py, metres".ljust(80, b" ")
    return header + struct.pack("<I", len(tri)) + data.tobytes()


def write_all(out_dir: Path) -> list[Path]:
    """Write every part to ``out_dir`` and every fixture to ``out_dir/fixtures``; return the paths."""
    written = []
    jobs = [(out_dir, name, placed(s, "centre")) for name, s in PARTS.items()]
    jobs += [(out_dir / "fixtures", name, placed(s, "top" if name == "table" else "bottom"))
             for name, s in FIXTURES.items()]
    for folder, name, solid in jobs:
        folder.mkdir(parents=True, exist_ok=True)
        path = folder / f"{name}.stl"
        path.write_bytes(stl_bytes(checked(solid, name)))
        written.append(path)
    return written


def main(argv: list[str]) -> None:
    out_dir = Path(argv[1]) if len(argv) > 1 else Path(__file__).resolve().parent
    for path in write_all(out_dir):
        print(path)


if __name__ == "__main__":
    main(sys.argv)

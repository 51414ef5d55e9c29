"""Pictures assembled from databases, placements and plans: pure functions returning records.

Colours: the object is always ``OBJECT_RGB``, fixtures and environments ``FIXTURE_RGB``; clusters get distinct hues when Contacting and greys when not.
"""

from __future__ import annotations

import colorsys
from typing import Sequence

import numpy as np

from ..contract.placement import Placement
from ..contract.plan import Plan
from ..db.hdf5 import Database
from ..io.robotfile import SIDES
from ..io.scene import Fixture
from ..params import RenderParams
from .records import RGB, LegendEntry, Marker, Panel, Picture, PlacedMesh, Polyline

OBJECT_RGB: RGB = (0.95, 0.45, 0.05)
FIXTURE_RGB: RGB = (0.78, 0.70, 0.52)
CONVEXITY_MARKER = {1: "^", 0: "o", -1: "v"}
GRASP_RGB: dict[str, RGB] = {"right": (0.75, 0.05, 0.10), "left": (0.05, 0.20, 0.75)}
CONTACT_RGB: RGB = (0.0, 0.0, 0.0)
EDGE_RGB: RGB = (0.15, 0.15, 0.15)
_CLUSTER_VIEWS = (np.array([1.0, -0.8, 0.9]), np.array([-1.0, 0.8, -0.9]))
_PLACEMENT_VIEW = np.array([0.9, -0.7, 1.0])
PLAN_VIEW = np.array([1.0, -0.35, 0.55])   # in front of the robot (it faces +x), a little to its right, above
_GOLDEN = 0.6180339887


def cluster_colours(contacting: np.ndarray) -> list[RGB]:
    """A colour per cluster: well-separated hues for Contacting clusters, greys of varying lightness for the others."""
    colours = []
    for c, touching in enumerate(np.asarray(contacting, dtype=bool)):
        if touching:
            colours.append(colorsys.hsv_to_rgb((c * _GOLDEN) % 1.0, 0.65, 0.92))
        else:
            grey = 0.55 + 0.25 * ((c * _GOLDEN) % 1.0)
            colours.append((grey, grey, grey))
    return colours


def cluster_picture(db: Database, grasp_sides: Sequence[str] = (), max_grasps: int = 12,
                    params: RenderParams = RenderParams()) -> Picture:
    """The mesh of a database, each planar cluster in its colour, seen from two opposite sides.

    Markers at the cluster centroids give the Convexity tag (shape) and the cluster id;
    Contacting clusters are coloured, the others grey. The grasps of the hands in
    ``grasp_sides`` (``db.grasps``, best first) are drawn as gripper outlines, ``max_grasps`` each.
    """
    clusters, mesh = db.clusters, db.mesh
    colours = cluster_colours(clusters.contacting)
    parts = []
    for c in range(clusters.count):
        faces = mesh.faces[clusters.face_cluster == c]
        used, local = np.unique(faces, return_inverse=True)
        parts.append(PlacedMesh(f"cluster {c}", f"cluster {c}", mesh.vertices[used],
                                local.reshape(-1, 3).astype(np.int64), np.eye(4), tuple(colours[c]), "cluster"))
    lines = [Polyline(np.vstack([loop, loop[:1]]), EDGE_RGB, "-", 0.8)
             for c in range(clusters.count) for loop in clusters.boundary_loops(c)]
    markers = [Marker(_point_on_cluster(mesh.vertices, mesh.faces[clusters.face_cluster == c], clusters.centroid[c]),
                      clusters.normal[c], CONVEXITY_MARKER[int(clusters.convexity[c])], tuple(colours[c]), str(c))
               for c in range(clusters.count)]
    legend = [LegendEntry("convex", EDGE_RGB, "^"), LegendEntry("flat", EDGE_RGB, "o"),
              LegendEntry("concave", EDGE_RGB, "v"), LegendEntry("Contacting", colours_sample(True), "patch"),
              LegendEntry("not Contacting", colours_sample(False), "patch")]
    focus = [mesh.vertices]
    for side in grasp_sides:
        grasps = db.grasps[side]
        outlines = gripper_outlines(grasps.T_object_tool[:max_grasps], grasps.width[:max_grasps], params.finger_length)
        lines.append(Polyline(outlines, GRASP_RGB[side], "-", 1.2))
        focus.append(outlines[np.isfinite(outlines[:, 0])])
        legend.append(LegendEntry(f"{side} grasps (best {min(max_grasps, grasps.count)} of {grasps.count})",
                                  GRASP_RGB[side], "line:-"))
    focus = np.vstack(focus)
    name = db.attrs.get("mesh_path", str(db.path)).rsplit("/", 1)[-1]
    title = (f"{name} ({db.kind}): {clusters.count} planar clusters, "
             f"{int(np.count_nonzero(clusters.contacting))} Contacting")
    parts, lines, markers = tuple(parts), tuple(lines), tuple(markers)
    panels = tuple(Panel(f"seen from {_direction_words(view)}", parts, view, focus, lines, markers)
                   for view in _CLUSTER_VIEWS)
    return Picture(title, panels, tuple(legend))


def _point_on_cluster(vertices: np.ndarray, faces: np.ndarray, centroid: np.ndarray) -> np.ndarray:
    """The centre of the cluster's face nearest to its centroid (a ring's centroid lies in its hole)."""
    centres = vertices[faces].mean(axis=1)
    return centres[np.argmin(np.linalg.norm(centres - centroid, axis=1))]


def colours_sample(contacting: bool) -> RGB:
    """The legend's swatch for Contacting (a hue) or not Contacting (a grey) clusters."""
    return cluster_colours(np.array([False, contacting]))[1]


def gripper_outlines(T_object_tool: np.ndarray, width: np.ndarray, finger_length: float,
                     closing_axis: np.ndarray = np.array([0.0, 1.0, 0.0]),
                     approach_axis: np.ndarray = np.array([0.0, 0.0, 1.0])) -> np.ndarray:
    """Outlines of parallel-jaw grippers (N, 4, 4) open to ``width`` (N,) m, as one NaN-broken polyline (P, 3).

    Each outline is a U: two fingers of ``finger_length`` ending at the tool frame's
    origin plane along the approach axis, the palm joining them, and a wrist stub half as long.
    """
    outlines = []
    for T, w in zip(T_object_tool, width):
        y, z = 0.5 * w * closing_axis, finger_length * approach_axis
        points_tool = np.array([y, y - z, -y - z, -y, [np.nan] * 3, -z, -1.5 * z, [np.nan] * 3])
        outlines.append(points_tool @ T[:3, :3].T + T[:3, 3])
    return np.vstack(outlines) if outlines else np.zeros((0, 3))


def placement_picture(object_db: Database, env_db: Database, T_world_env: np.ndarray,
                      placements: Sequence[Placement], params: RenderParams = RenderParams()) -> Picture:
    """The environment with the object at each placement, one panel per placement (best first).

    The view spans ``params.placement_focus`` times the region the placed objects take,
    the same for every panel; black dots are the contact points.
    """
    env = PlacedMesh("environment", "environment", env_db.mesh.vertices, env_db.mesh.faces, np.asarray(T_world_env),
                     FIXTURE_RGB, "environment")
    panels, placed = [], []
    for rank, p in enumerate(placements):
        obj = PlacedMesh(f"object {rank + 1}", "object", object_db.mesh.vertices, object_db.mesh.faces,
                         p.T_world_object, OBJECT_RGB, "object")
        placed.append(obj.world_vertices())
        dots = tuple(Marker(point, None, "o", CONTACT_RGB) for point in p.contact_points)
        margin = "" if np.isnan(p.stability_margin) else f", margin {1000 * p.stability_margin:.1f} mm"
        panels.append((f"#{rank + 1}: {1000 * p.distance:.1f} mm off{margin}", (env, obj), dots))
    placed = np.vstack(placed)
    low, high = placed.min(axis=0), placed.max(axis=0)
    half = 0.5 * params.placement_focus * max(float(np.max(high - low)), 0.02)
    corners = 0.5 * (low + high) + half * np.array([[x, y, z] for x in (-1, 1) for y in (-1, 1) for z in (-1, 1)])
    legend = (LegendEntry("object", OBJECT_RGB, "patch"), LegendEntry("environment", FIXTURE_RGB, "patch"),
              LegendEntry("contact points", CONTACT_RGB, "o"))
    name = object_db.attrs.get("mesh_path", "object").rsplit("/", 1)[-1]
    env_name = env_db.attrs.get("mesh_path", "environment").rsplit("/", 1)[-1]
    return Picture(f"{name} placed on {env_name}: best {len(placements)} (mm off: from the asked point)",
                   tuple(Panel(title, parts, _PLACEMENT_VIEW, corners, (), dots) for title, parts, dots in panels),
                   legend)


def plan_picture(plan: Plan, name: str, robot_parts: Sequence[Sequence[PlacedMesh]],
                 object_mesh: tuple[np.ndarray, np.ndarray],
                 fixture_meshes: Sequence[tuple[np.ndarray, np.ndarray]]) -> Picture:
    """One panel per step of a plan: the robot posed (``robot_parts[i]`` for step i), the fixtures, the object.

    ``object_mesh`` and each of ``fixture_meshes`` are (vertices (V, 3) m, already
    scaled, faces (F, 3)); ``name`` (the plan file's) heads the picture. Every panel has
    the same view, in front of the robot.
    """
    fixtures = fixture_parts(plan.fixtures, fixture_meshes)
    step_parts = []
    for step, robot in zip(plan.steps, robot_parts):
        obj = PlacedMesh("object", "object", object_mesh[0], object_mesh[1], step.T_world_object, OBJECT_RGB, "object")
        step_parts.append(tuple(robot) + fixtures + (obj,))
    focus = np.vstack([p.world_box_corners() for parts in step_parts for p in parts])
    panels = []
    for i, (step, parts) in enumerate(zip(plan.steps, step_parts)):
        holding = [side for side in SIDES if side in step.holding]
        panels.append(Panel(f"{i + 1}. {step.name}" + (f" ({' + '.join(holding)} holding)" if holding else ""),
                            parts, PLAN_VIEW, focus))
    strategy = f" ({plan.strategy})" if plan.strategy else ""
    return Picture(f"{name}{strategy}: {len(plan.steps)} steps", tuple(panels),
                   robot_legend(plan.robot.name, robot_parts[0] if robot_parts else ()))


def fixture_parts(fixtures: Sequence[Fixture],
                  meshes: Sequence[tuple[np.ndarray, np.ndarray]]) -> tuple[PlacedMesh, ...]:
    """The fixtures of a plan at their poses; ``meshes`` are their (vertices, faces), scaled."""
    return tuple(PlacedMesh(f.name, f"fixture {f.name}", vertices, faces, f.T_world_fixture, FIXTURE_RGB, "fixture")
                 for f, (vertices, faces) in zip(fixtures, meshes))


def robot_legend(robot_name: str, robot_parts: Sequence[PlacedMesh],
                 with_object: bool = True) -> tuple[LegendEntry, ...]:
    """The legend of a plan's pictures: the robot (in the colour of its largest mesh), fixtures, object."""
    robot_rgb = max(robot_parts, key=lambda p: len(p.faces)).rgb if robot_parts else FIXTURE_RGB
    return ((LegendEntry(f"robot ({robot_name})", robot_rgb, "patch"), LegendEntry("fixtures", FIXTURE_RGB, "patch"))
            + ((LegendEntry("object", OBJECT_RGB, "patch"),) if with_object else ()))


def _direction_words(direction: np.ndarray) -> str:
    """'+x -y +z' style description of a view direction."""
    return " ".join(f"{'+' if v > 0 else '-'}{axis}" for axis, v in zip("xyz", direction) if abs(v) > 1e-9)

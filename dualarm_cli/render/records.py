"""What a picture is made of, as plain records: placed meshes (its parts), outlines, markers, panels.
No drawing here."""

from __future__ import annotations

from typing import NamedTuple

import numpy as np

RGB = tuple[float, float, float]


class PlacedMesh(NamedTuple):
    """A rigid triangle mesh placed in the world.

    ``vertices`` (V, 3) m in the part's own frame, ``faces`` (F, 3) int64, ``T_world_part``
    (4, 4). Parts with the same ``mesh_key`` share vertices and faces (one geometry,
    several instances in a GLB). ``role`` is what it is: robot, fixture, environment,
    object or cluster.
    """

    name: str
    mesh_key: str
    vertices: np.ndarray
    faces: np.ndarray
    T_world_part: np.ndarray
    rgb: RGB
    role: str

    def world_vertices(self) -> np.ndarray:
        """The vertices (V, 3) in the world frame, m."""
        return self.vertices @ self.T_world_part[:3, :3].T + self.T_world_part[:3, 3]

    def world_box_corners(self) -> np.ndarray:
        """The 8 corners (8, 3) of the part's bounding box in its own frame, placed in the world, m."""
        low, high = self.vertices.min(axis=0), self.vertices.max(axis=0)
        corners = np.array([[x, y, z] for x in (low[0], high[0]) for y in (low[1], high[1]) for z in (low[2], high[2])])
        return corners @ self.T_world_part[:3, :3].T + self.T_world_part[:3, 3]


class Polyline(NamedTuple):
    """An outline drawn over the surfaces, hidden where a surface is in front of it.

    ``points`` (P, 3) world m; a row of NaN breaks the line. ``style`` is a matplotlib
    line style ("-", "--", ":"), ``width`` in points.
    """

    points: np.ndarray
    rgb: RGB
    style: str = "-"
    width: float = 1.0


class Marker(NamedTuple):
    """A symbol at a world ``point`` (3,); shown only where not hidden and, when ``normal``
    (3,) is given, only if the surface it marks faces the camera. ``shape`` is a matplotlib marker."""

    point: np.ndarray
    normal: np.ndarray | None
    shape: str
    rgb: RGB
    label: str = ""


class LegendEntry(NamedTuple):
    """A legend item: ``kind`` is "patch" (a colour), "line:<style>" or a matplotlib marker."""

    label: str
    rgb: RGB
    kind: str


class Panel(NamedTuple):
    """One view: the parts, outlines and markers seen from ``view_direction`` (3,) (from the scene
    towards the camera, world), framed so that ``focus`` (P, 3) world points fill it."""

    title: str
    parts: tuple[PlacedMesh, ...]
    view_direction: np.ndarray
    focus: np.ndarray
    lines: tuple[Polyline, ...] = ()
    markers: tuple[Marker, ...] = ()


class Animation(NamedTuple):
    """Parts moving in time: keyframe ``times`` (K,) s rising strictly and, for each moving part's
    name, its world poses ``tracks[name]`` (K, 4, 4) at those times (in between: linear)."""

    times: np.ndarray
    tracks: dict[str, np.ndarray]


class Picture(NamedTuple):
    """Panels side by side under one ``title``, with one legend for all of them; a GLB of a
    picture with an ``animation`` (of its one panel's parts) plays it."""

    title: str
    panels: tuple[Panel, ...]
    legend: tuple[LegendEntry, ...]
    animation: Animation | None = None

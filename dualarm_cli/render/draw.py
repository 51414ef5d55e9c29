"""Drawing pictures into PNG files: the numpy rasterizer for surfaces, matplotlib (Agg) for the rest.

matplotlib lays out the panels, titles and legend, and draws outlines and markers over
each panel's raster where the depth buffer says they are not hidden. The Agg backend
needs no display and no GPU.
"""

from __future__ import annotations

import math
from pathlib import Path

import matplotlib

matplotlib.use("Agg")
import matplotlib.pyplot as plt  # noqa: E402  (after choosing the backend)
from matplotlib.lines import Line2D  # noqa: E402
from matplotlib.patches import Patch  # noqa: E402
import numpy as np  # noqa: E402

from ..io.files import atomic_output  # noqa: E402
from ..params import RenderParams  # noqa: E402
from .camera import Camera, fit_camera  # noqa: E402
from .raster import Raster, downsample, rasterize, visible  # noqa: E402
from .records import Panel, Picture  # noqa: E402

BACKGROUND = np.array([1.0, 1.0, 1.0])
_DPI = 100


def render_png(picture: Picture, path: Path, width: int, height: int, params: RenderParams = RenderParams()) -> Path:
    """Draw ``picture`` into a ``width`` x ``height`` pixel PNG at ``path`` (written atomically)."""
    font = max(6.0, min(width, height) / 55.0)
    title_px = 2.4 * font * _DPI / 72.0
    legend_cols = len(picture.legend) if len(picture.legend) <= 5 else math.ceil(len(picture.legend) / 2)
    legend_rows = math.ceil(len(picture.legend) / legend_cols) if picture.legend else 0
    legend_px = (0.6 + 1.6 * legend_rows) * font * _DPI / 72.0 if picture.legend else 0.0
    panel_title_px = 1.8 * font * _DPI / 72.0
    area_h = height - title_px - legend_px
    cols = _columns(picture.panels, width, area_h, panel_title_px)
    rows = math.ceil(len(picture.panels) / cols)
    fig = plt.figure(figsize=(width / _DPI, height / _DPI), dpi=_DPI)
    try:
        fig.text(0.5, 1.0 - 0.5 * title_px / height, picture.title, ha="center", va="center", fontsize=1.1 * font)
        cell_w, cell_h = width / cols, area_h / rows
        for i, panel in enumerate(picture.panels):
            row, col = divmod(i, cols)
            box_w, box_h = int(cell_w), int(cell_h - panel_title_px)
            left, bottom = col * cell_w, height - title_px - (row + 1) * cell_h
            ax = fig.add_axes((left / width, bottom / height, box_w / width, box_h / height))
            _draw_panel(ax, panel, box_w, box_h, font, params)
            ax.set_title(panel.title, fontsize=font, pad=0.3 * font)
        if picture.legend:
            fig.legend(handles=[_legend_handle(e) for e in picture.legend], loc="lower center", ncol=legend_cols,
                       frameon=False, fontsize=0.9 * font, handlelength=1.5, borderaxespad=0.2)
        return _save(fig, Path(path))
    finally:
        plt.close(fig)


def _columns(panels, width: float, height: float, title_px: float) -> int:
    """How many panels per row makes them largest (their scene's aspect decides)."""
    def scale(cols: int) -> float:
        rows = math.ceil(len(panels) / cols)
        w, h = width / cols, height / rows - title_px
        return min(fit_camera(p.focus, p.view_direction, max(int(w), 1), max(int(h), 1)).pixels_per_m for p in panels)
    return max(range(1, len(panels) + 1), key=scale)


def _draw_panel(ax, panel: Panel, width: int, height: int, font: float, params: RenderParams) -> None:
    camera = fit_camera(panel.focus, panel.view_direction, width, height, params.margin)
    fine = camera.scaled(params.supersample)
    raster = shade_and_rasterize(panel, fine, params)
    ax.imshow(downsample(raster.rgb, params.supersample), extent=(0, width, height, 0), interpolation="none")
    ax.set_xlim(0, width)
    ax.set_ylim(height, 0)
    ax.set_axis_off()
    tolerance = params.line_depth_tolerance_px / fine.pixels_per_m
    for line in panel.lines:
        xy = _visible_polyline(line.points, fine, raster, tolerance) / params.supersample
        ax.plot(xy[:, 0], xy[:, 1], color=line.rgb, linestyle=line.style, linewidth=line.width)
    for marker in panel.markers:
        if marker.normal is not None and float(np.dot(marker.normal, fine.R_world_camera[:, 2])) <= 0.0:
            continue
        xy, depth = fine.project(marker.point[None, :])
        if not visible(xy, depth, raster, tolerance)[0]:
            continue
        x, y = xy[0] / params.supersample
        ax.plot([x], [y], marker=marker.shape, color=marker.rgb, markeredgecolor="black",
                markersize=0.9 * font if marker.label else 0.3 * font, markeredgewidth=0.6)
        if marker.label:
            ax.annotate(marker.label, (x, y), xytext=(0.35 * font, 0.35 * font), textcoords="offset points",
                        fontsize=0.8 * font)


def shade_and_rasterize(panel: Panel, camera: Camera, params: RenderParams) -> Raster:
    """The panel's surfaces seen by ``camera``, each face shaded by its angle to a light near the camera."""
    corners, colours = [], []
    light = camera.R_world_camera @ np.array([-0.3, 0.5, 1.0])
    light /= np.linalg.norm(light)
    for part in panel.parts:
        triangles = part.world_vertices()[part.faces]                     # (F, 3, 3)
        normal = np.cross(triangles[:, 1] - triangles[:, 0], triangles[:, 2] - triangles[:, 0])
        length = np.linalg.norm(normal, axis=1)
        cosine = np.abs(normal @ light) / np.where(length > 0, length, 1.0)
        shade = params.ambient + (1.0 - params.ambient) * cosine
        corners.append(triangles)
        colours.append(shade[:, None] * np.asarray(part.rgb)[None, :])
    if not corners:
        return rasterize(np.zeros((0, 3, 2)), np.zeros((0, 3)), np.zeros((0, 3)), camera.width, camera.height, BACKGROUND)
    xy, depth = camera.project(np.concatenate(corners))
    return rasterize(xy, depth, np.concatenate(colours), camera.width, camera.height, BACKGROUND)


def _visible_polyline(points: np.ndarray, camera: Camera, raster: Raster, tolerance: float) -> np.ndarray:
    """Pixel points (S, 2) of a polyline sampled about every pixel, NaN where hidden or broken."""
    xy, depth = camera.project(points)
    samples_xy, samples_depth = [], []
    for a, b, da, db in zip(xy[:-1], xy[1:], depth[:-1], depth[1:]):
        if not (np.isfinite(a).all() and np.isfinite(b).all()):
            samples_xy.append(np.full((1, 2), np.nan))
            samples_depth.append(np.full(1, np.nan))
            continue
        n = int(min(np.linalg.norm(b - a), 4 * (raster.depth.shape[0] + raster.depth.shape[1]))) + 2
        t = np.linspace(0.0, 1.0, n)[:, None]
        samples_xy.append(a + t * (b - a))
        samples_depth.append(da + t[:, 0] * (db - da))
    if not samples_xy:
        return np.zeros((0, 2))
    out = np.concatenate(samples_xy)
    out_depth = np.concatenate(samples_depth)
    finite = np.isfinite(out[:, 0])
    seen = np.zeros(len(out), dtype=bool)
    seen[finite] = visible(out[finite], out_depth[finite], raster, tolerance)
    out[~seen] = np.nan
    return out


def _legend_handle(entry):
    if entry.kind == "patch":
        return Patch(facecolor=entry.rgb, edgecolor="black", linewidth=0.5, label=entry.label)
    if entry.kind.startswith("line:"):
        return Line2D([], [], color=entry.rgb, linestyle=entry.kind[5:], label=entry.label)
    return Line2D([], [], color="white", marker=entry.kind, markerfacecolor="white", markeredgecolor=entry.rgb,
                  linestyle="none", label=entry.label)


def _save(fig, path: Path) -> Path:
    """Save the figure as a PNG at ``path``, atomically."""
    with atomic_output(path, "--out") as tmp:
        fig.savefig(tmp, dpi=_DPI, format="png")
    return path

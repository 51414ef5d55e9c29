"""A z-buffer triangle rasterizer in numpy: exact occlusion for hundreds of thousands of triangles.

Scanline form, vectorised over triangles: for every pixel row a triangle spans, the
three edge half-planes give the run of pixel centres inside it; the runs expand into
fragments with their depth from the triangle's plane, and the nearest fragment of each
pixel wins (``np.minimum.at``). Work grows with rows plus covered pixels, not with
bounding boxes. Flat colours, orthographic depth (see ``camera``).
"""

from __future__ import annotations

from typing import NamedTuple

import numpy as np

_ROW_BATCH = 1 << 20  # triangle rows handled at once


class Raster(NamedTuple):
    """The frame ``rgb`` (H, W, 3) float in [0, 1], ``depth`` (H, W) m (inf: background) and
    ``triangle`` (H, W) int64: the index of the triangle seen at each pixel (-1: background)."""

    rgb: np.ndarray
    depth: np.ndarray
    triangle: np.ndarray


def rasterize(xy: np.ndarray, depth: np.ndarray, rgb: np.ndarray, width: int, height: int,
              background: np.ndarray) -> Raster:
    """Draw triangles with corners ``xy`` (T, 3, 2) px, corner depths ``depth`` (T, 3), colours ``rgb`` (T, 3).

    A pixel belongs to a triangle when its centre lies inside it (edges included).
    """
    tri = _triangles(np.asarray(xy, dtype=float), np.asarray(depth, dtype=float), width, height)
    zbuf = np.full(width * height, np.inf, dtype=np.float32)
    pixels, depths, owners = [], [], []
    for chunk in _chunks(tri.rows, _ROW_BATCH):
        pix, z, k = _fragments(tri, chunk, width)
        pixels.append(pix)
        depths.append(z)
        owners.append(k)
    triangle = np.full(width * height, -1, dtype=np.int64)
    if pixels:
        pix, z, owner = np.concatenate(pixels), np.concatenate(depths), np.concatenate(owners)
        np.minimum.at(zbuf, pix, z)
        nearest = z <= zbuf[pix]
        triangle[pix[nearest]] = owner[nearest]
    image = np.tile(np.asarray(background, dtype=np.float32), (width * height, 1))
    seen = triangle >= 0
    image[seen] = np.asarray(rgb, dtype=np.float32)[triangle[seen]]
    return Raster(image.reshape(height, width, 3), zbuf.reshape(height, width), triangle.reshape(height, width))


class _Triangles(NamedTuple):
    """The triangles worth drawing (``live`` (L,): their indices; ``xy`` (T, 3, 2) px of all), the rows each spans
    (``row_lo`` (L,), ``rows`` (L,)), the edge half-planes ``a x + b y + c >= 0`` (``a``, ``b``, ``c`` (L, 3): edge i
    from corner i to corner i + 1) and the depth planes ``z = d0 + gx (x - x0) + gy (y - y0)`` (``d`` (L, 3) corner
    depths, ``gx``, ``gy`` (L,))."""

    xy: np.ndarray
    live: np.ndarray
    row_lo: np.ndarray
    rows: np.ndarray
    a: np.ndarray
    b: np.ndarray
    c: np.ndarray
    d: np.ndarray
    gx: np.ndarray
    gy: np.ndarray


def _triangles(xy: np.ndarray, depth: np.ndarray, width: int, height: int) -> _Triangles:
    """The non-degenerate triangles of ``xy`` (T, 3, 2) px that touch the frame, with their edges and depth planes."""
    e1, e2 = xy[:, 1] - xy[:, 0], xy[:, 2] - xy[:, 0]
    area = e1[:, 0] * e2[:, 1] - e1[:, 1] * e2[:, 0]
    row_lo = np.maximum(np.ceil(xy[:, :, 1].min(axis=1) - 0.5), 0).astype(np.int64)
    row_hi = np.minimum(np.floor(xy[:, :, 1].max(axis=1) - 0.5), height - 1).astype(np.int64)
    live = np.flatnonzero((np.abs(area) > 1e-12) & (row_hi >= row_lo)
                          & (xy[:, :, 0].max(axis=1) >= 0) & (xy[:, :, 0].min(axis=1) <= width))
    # edge i runs from corner i to corner i + 1; inside is a x + b y + c >= 0 for all three
    start, end = xy[live], np.roll(xy[live], -1, axis=1)
    sign = np.sign(area[live])[:, None]
    a = -sign * (end[:, :, 1] - start[:, :, 1])
    b = sign * (end[:, :, 0] - start[:, :, 0])
    c = -a * start[:, :, 0] - b * start[:, :, 1]
    # depth plane z = z0 + gx (x - x0) + gy (y - y0)
    d = depth[live]
    e1, e2, det = e1[live], e2[live], area[live]
    gx = ((d[:, 1] - d[:, 0]) * e2[:, 1] - (d[:, 2] - d[:, 0]) * e1[:, 1]) / det
    gy = ((d[:, 2] - d[:, 0]) * e1[:, 0] - (d[:, 1] - d[:, 0]) * e2[:, 0]) / det
    return _Triangles(xy, live, row_lo[live], row_hi[live] - row_lo[live] + 1, a, b, c, d, gx, gy)


def _fragments(tri: _Triangles, chunk: np.ndarray, width: int) -> tuple[np.ndarray, np.ndarray, np.ndarray]:
    """The fragments of the live triangles ``chunk`` (local indices): pixel index (F,), depth (F,) float32 and the
    triangle's index (F,) of every pixel centre inside one of them, row by row."""
    t = np.repeat(chunk, tri.rows[chunk])                     # local triangle index of each (triangle, row)
    first = np.cumsum(tri.rows[chunk]) - tri.rows[chunk]
    row = tri.row_lo[t] + np.arange(len(t)) - np.repeat(first, tri.rows[chunk])
    y = row + 0.5
    lower = np.full(len(t), -np.inf)
    upper = np.full(len(t), np.inf)
    for i in range(3):
        ai, rest = tri.a[t, i], tri.b[t, i] * y + tri.c[t, i]
        with np.errstate(divide="ignore", invalid="ignore"):
            bound = -rest / ai
        lower = np.where(ai > 0, np.maximum(lower, bound), lower)
        upper = np.where(ai < 0, np.minimum(upper, bound), upper)
        upper = np.where((ai == 0) & (rest < 0), -np.inf, upper)
    col0 = np.maximum(np.ceil(np.maximum(lower, -1.0) - 0.5 - 1e-9), 0).astype(np.int64)
    col1 = np.minimum(np.floor(np.minimum(upper, width + 1.0) - 0.5 + 1e-9), width - 1).astype(np.int64)
    count = np.maximum(col1 - col0 + 1, 0)
    tf = np.repeat(t, count)
    run_start = np.cumsum(count) - count
    col = np.repeat(col0, count) + np.arange(len(tf)) - np.repeat(run_start, count)
    rowf = np.repeat(row, count)
    k = tri.live[tf]
    z = tri.d[tf, 0] + tri.gx[tf] * (col + 0.5 - tri.xy[k, 0, 0]) + tri.gy[tf] * (rowf + 0.5 - tri.xy[k, 0, 1])
    return rowf * width + col, z.astype(np.float32), k


def _chunks(rows: np.ndarray, budget: int):
    """Consecutive index ranges of triangles whose rows add up to about ``budget``."""
    total = np.cumsum(rows)
    start = 0
    while start < len(rows):
        stop = int(np.searchsorted(total, total[start] - rows[start] + budget, side="right"))
        stop = max(stop, start + 1)
        yield np.arange(start, stop)
        start = stop


def visible(xy: np.ndarray, depth: np.ndarray, raster: Raster, tolerance: float) -> np.ndarray:
    """Which points ``xy`` (P, 2) px at ``depth`` (P,) m are in frame and not behind a surface
    by more than ``tolerance`` m: (P,) bool."""
    h, w = raster.depth.shape
    col = np.floor(xy[:, 0]).astype(np.int64)
    row = np.floor(xy[:, 1]).astype(np.int64)
    inside = (col >= 0) & (col < w) & (row >= 0) & (row < h)
    out = np.zeros(len(xy), dtype=bool)
    out[inside] = depth[inside] <= raster.depth[row[inside], col[inside]] + tolerance
    return out


def downsample(image: np.ndarray, factor: int) -> np.ndarray:
    """Average ``factor`` x ``factor`` blocks of an (H * factor, W * factor, 3) image (anti-aliasing)."""
    h, w = image.shape[0] // factor, image.shape[1] // factor
    return image[:h * factor, :w * factor].reshape(h, factor, w, factor, -1).mean(axis=(1, 3))

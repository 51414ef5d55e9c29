"""Orthographic cameras: world points to pixel coordinates and depths (pure numpy)."""

from __future__ import annotations

from typing import NamedTuple

import numpy as np


class Camera(NamedTuple):
    """An orthographic view of ``width`` x ``height`` pixels.

    ``R_world_camera`` has columns right, up and back (back points from the scene to the
    camera); ``center`` (3,) m is the world point at the image centre; ``pixels_per_m``
    the scale. Pixel x grows to the right, y downwards, (0, 0) is the top-left corner.
    """

    R_world_camera: np.ndarray
    center: np.ndarray
    pixels_per_m: float
    width: int
    height: int

    def project(self, points_world: np.ndarray) -> tuple[np.ndarray, np.ndarray]:
        """Pixel coordinates ``(..., 2)`` and depths ``(..., )`` m (larger is farther) of ``(..., 3)`` points."""
        p_camera = (np.asarray(points_world, dtype=float) - self.center) @ self.R_world_camera
        xy = np.empty(p_camera.shape[:-1] + (2,))
        xy[..., 0] = 0.5 * self.width + self.pixels_per_m * p_camera[..., 0]
        xy[..., 1] = 0.5 * self.height - self.pixels_per_m * p_camera[..., 1]
        return xy, -p_camera[..., 2]

    def scaled(self, factor: int) -> "Camera":
        """The same view at ``factor`` times the resolution (for supersampling)."""
        return self._replace(pixels_per_m=self.pixels_per_m * factor, width=self.width * factor,
                             height=self.height * factor)


def look_from(direction: np.ndarray, up: np.ndarray = np.array([0.0, 0.0, 1.0])) -> np.ndarray:
    """``R_world_camera`` (3, 3) of a camera placed along ``direction`` (from the scene) with world ``up`` up."""
    back = np.asarray(direction, dtype=float)
    back = back / np.linalg.norm(back)
    right = np.cross(up, back)
    if np.linalg.norm(right) < 1e-6:  # looking straight along up: any right will do
        right = np.cross([0.0, 1.0, 0.0], back)
    right /= np.linalg.norm(right)
    return np.column_stack([right, np.cross(back, right), back])


def fit_camera(points_world: np.ndarray, direction: np.ndarray, width: int, height: int,
               margin: float = 0.06) -> Camera:
    """The camera along ``direction`` whose image just holds ``points_world`` (P, 3), ``margin`` of it free."""
    R_world_camera = look_from(direction)
    p_camera = np.asarray(points_world, dtype=float).reshape(-1, 3) @ R_world_camera
    low, high = p_camera.min(axis=0), p_camera.max(axis=0)
    span = np.maximum(high[:2] - low[:2], 1e-6)
    pixels_per_m = (1.0 - 2.0 * margin) * min(width / span[0], height / span[1])
    center = R_world_camera @ (0.5 * (low + high))
    return Camera(R_world_camera, center, float(pixels_per_m), int(width), int(height))

"""Offscreen frames of a replay (MuJoCo's renderer, headless through EGL) drawn as the panels of one PNG.

``MUJOCO_GL`` defaults to ``egl`` (set before MuJoCo is imported, see :func:`use_headless_gl`); a machine without
EGL can set ``MUJOCO_GL=osmesa``. A renderer that cannot start exits 2 saying so.
"""

from __future__ import annotations

import os
from pathlib import Path

import numpy as np

from ..errors import InputError

WIDTH, HEIGHT = 480, 360


def use_headless_gl() -> None:
    """Choose EGL for offscreen rendering unless the user chose a backend (``MUJOCO_GL``)."""
    os.environ.setdefault("MUJOCO_GL", "egl")


def renderer(model):
    """An offscreen renderer and a camera looking at the cell from the front, above the table."""
    import mujoco

    try:
        r = mujoco.Renderer(model, HEIGHT, WIDTH)
    except Exception as exc:   # no GL context: the backend's own error names what is missing
        raise InputError(f"--filmstrip: MuJoCo cannot render offscreen here (MUJOCO_GL="
                         f"{os.environ.get('MUJOCO_GL')}: {exc}); run without --filmstrip or set "
                         "MUJOCO_GL=osmesa") from None
    camera = mujoco.MjvCamera()
    camera.lookat[:] = [0.55, 0.0, 0.0]
    camera.distance, camera.azimuth, camera.elevation = 2.4, 200.0, -30.0
    return r, camera


def render_frame(renderer_and_camera, data) -> np.ndarray:
    """One picture (HEIGHT, WIDTH, 3) uint8 of the current state."""
    r, camera = renderer_and_camera
    r.update_scene(data, camera=camera)
    return r.render().copy()


def write_filmstrip(frames: list, path: Path) -> dict:
    """The frames ``(t, kind, image)`` as panels of one PNG at ``path`` (written then renamed); its summary."""
    import matplotlib

    matplotlib.use("Agg")
    import matplotlib.pyplot as plt

    cols = min(4, len(frames))
    rows = int(np.ceil(len(frames) / cols))
    fig, axes = plt.subplots(rows, cols, figsize=(4 * cols, 3.2 * rows), squeeze=False)
    for ax in axes.ravel():
        ax.axis("off")
    for ax, (t, kind, image) in zip(axes.ravel(), frames):
        ax.imshow(image)
        ax.set_title(f"{t:.2f} s: {kind}", fontsize=10)
    fig.tight_layout()
    path = Path(path)
    tmp = path.with_name(path.name + ".tmp")
    fig.savefig(tmp, format="png", dpi=100, metadata={"Software": None})
    plt.close(fig)
    os.replace(tmp, path)
    return {"filmstrip": str(path.resolve()), "frames": len(frames)}

"""The viser server of ``dualarm view``: open the page, serve it until Ctrl-C, or record the motion into a
``.viser`` file (viser's scene serializer: the scene's messages with the time between them, which viser's client
plays back without a server)."""

from __future__ import annotations

import contextlib
import os
import time
from pathlib import Path
from typing import Callable

import numpy as np
import viser

from ..params import ViewParams


def _quiet():
    """viser prints its banner and "Server stopped" on stdout, which holds the command's JSON: they are dropped (the
    command prints the page's address itself)."""
    return contextlib.redirect_stdout(open(os.devnull, "w"))


def _server(host: str, port: int) -> viser.ViserServer:
    with _quiet():
        server = viser.ViserServer(host=host, port=port, label="dualarm view", verbose=False)
    server.scene.set_up_direction("+z")
    server.scene.add_grid("/grid", width=3.0, height=3.0, cell_size=0.1, position=(0.5, 0.0, -0.2))
    server.initial_camera.position = (2.0, -1.2, 0.9)      # in front of the robot (it faces +x), to its right, above
    server.initial_camera.look_at = (0.6, 0.0, 0.05)
    return server


def _view(server: viser.ViserServer, source: Path, form: str, scene, geometry: str):
    from .database import DatabaseView
    from .plan import PlanView
    if form == "plan":
        return PlanView(server, source, scene, geometry)
    return DatabaseView(server, source, scene, geometry)


def serve(source: Path, form: str, scene, host: str, port: int, geometry: str,
          announce: Callable[[dict], None], params: ViewParams = ViewParams()) -> dict:
    """Serve ``source`` (``form`` "plan" or "database") at ``host``:``port`` (the next free port when taken) until
    Ctrl-C; ``announce`` gets the page's address once the scene is ready. What was served, for the JSON summary."""
    server = _server(host, port)
    try:
        view = _view(server, source, form, scene, geometry)
        url = f"http://{host}:{server.get_port()}"
        announce({"status": "serving", "url": url, "form": form})
        started = time.perf_counter()
        try:
            while True:
                time.sleep(params.tick_s)
                if hasattr(view, "tick"):
                    view.tick(params.tick_s)
        except KeyboardInterrupt:
            pass
        return {"status": "ok", "url": url, "served_s": round(time.perf_counter() - started, 3)}
    finally:
        with _quiet():
            server.stop()


def record(source: Path, scene, out: Path, geometry: str, params: ViewParams = ViewParams()) -> dict:
    """Write the plan's motion, played at ``params.record_fps`` frames a second, into ``out`` (.viser)."""
    from .plan import PlanView
    server = _server("127.0.0.1", 0)
    try:
        view = PlanView(server, source, scene, geometry, check=False)
        serializer = server.get_scene_serializer()
        times = np.arange(view.motion.start, view.motion.end, 1.0 / params.record_fps)
        times = np.append(times, view.motion.end)
        for previous, now in zip(np.concatenate([[times[0]], times[:-1]]), times):
            serializer.insert_sleep(float(now - previous))
            view.show(float(now))
        out.write_bytes(serializer.serialize())
        return {"status": "ok", "record": str(out), "frames": len(times), "seconds": round(float(times[-1] - times[0]), 3),
                "bytes": out.stat().st_size}
    finally:
        with _quiet():
            server.stop()

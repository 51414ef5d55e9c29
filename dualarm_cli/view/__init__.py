"""``dualarm view``: a plan or an object database as an interactive 3-D page on a viser server (docs/view.md).

Optional: it needs the ``view`` extra (``pip install 'dualarm_cli[view]'``); nothing of the planner imports it.
:func:`serve` runs the page until Ctrl-C, :func:`record` writes a ``.viser`` file that viser's client replays
without a server.
"""

from __future__ import annotations

from .server import record, serve

__all__ = ["record", "serve"]

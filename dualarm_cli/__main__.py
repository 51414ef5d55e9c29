"""``python -m dualarm_cli`` is the ``dualarm`` command."""

from .cli import main

main()

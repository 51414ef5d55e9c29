"""``python -m dualarm_cli`` is the ``dualarm`` command."""

from .cli import main

if __name__ == "__main__":  # not when a spawned worker process re-imports the main module
    main()

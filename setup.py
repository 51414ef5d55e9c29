"""Packages of dualarm_cli, and the top-level ``robots/`` folder shipped inside it as ``dualarm_cli/robots``.

The robot descriptions stay at ``robots/`` in the source tree (docs/contract.md: ``--robot baxter`` means
``robots/baxter.toml``); an install (``pip install .``, a wheel) copies them into the package, where
``dualarm_cli.io.robotfile`` finds them. Everything else is in pyproject.toml.
"""

from setuptools import find_packages, setup

setup(
    packages=[*find_packages(include=["dualarm_cli", "dualarm_cli.*"]), "dualarm_cli.robots"],
    package_dir={"dualarm_cli.robots": "robots"},
    package_data={"dualarm_cli.robots": ["*.toml", "*.urdf", "*.srdf"]},
    exclude_package_data={"dualarm_cli.robots": ["*.py"]},
)

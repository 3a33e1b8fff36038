"""The package list, derived from the tree rather than kept by hand.

One import root, ``formation``: its own files are in ``src/formation/``, and the folders the
design fixes at the top level install beneath it (``planner/`` as ``formation.planner``,
``control/`` as ``formation.control``, ``scenarios/`` as ``formation.scenarios``). Every folder
below them that holds an ``__init__.py`` is a subpackage; setuptools maps each through its
top-level folder. Everything else is in pyproject.toml.
"""

from pathlib import Path

from setuptools import setup

ROOTS = {
    "formation": "src/formation",
    "formation.planner": "planner",
    "formation.control": "control",
    "formation.scenarios": "scenarios",
}


def packages() -> list[str]:
    found = []
    for name, folder in ROOTS.items():
        for marker in sorted(Path(folder).rglob("__init__.py")):
            found.append(".".join((name, *marker.parent.relative_to(folder).parts)))
    return found


setup(packages=packages(), package_dir=ROOTS)

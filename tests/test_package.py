"""The package the tests import is the installed one, with one identity and every file of the
tree: a subpackage or data file missing from the wheel fails here, not on a user's machine."""

import importlib
import importlib.util
import subprocess
import sys
from pathlib import Path

import formation

ROOT = Path(__file__).parent.parent
FOLDERS = {
    "formation": ROOT / "src" / "formation",
    "formation.planner": ROOT / "planner",
    "formation.control": ROOT / "control",
    "formation.scenarios": ROOT / "scenarios",
}
DATA = ("*.c", "*.h", "*.ld", "*.toml", "py.typed")


def _tree_modules() -> dict[str, Path]:
    found = {}
    for name, folder in FOLDERS.items():
        for source in folder.rglob("*.py"):
            parts = source.relative_to(folder).with_suffix("").parts
            if parts[-1] == "__init__":
                parts = parts[:-1]
            found[".".join((name, *parts))] = source
    return found


def test_every_module_of_the_tree_is_installed_under_its_name():
    modules = _tree_modules()
    assert len(modules) >= 90
    missing = [name for name in modules if importlib.util.find_spec(name) is None]
    assert missing == []


def test_every_data_file_of_the_tree_is_installed_beside_its_module():
    for name, folder in FOLDERS.items():
        installed = Path(importlib.import_module(name).__file__).parent  # type: ignore[arg-type]
        for pattern in DATA:
            for source in folder.rglob(pattern):
                assert (installed / source.relative_to(folder)).is_file(), source


def test_the_checkout_is_not_a_second_copy_of_the_package():
    # The tests import what pip installed: the checkout's src/formation is not on sys.path
    # (python -m pytest puts the checkout's root there, which holds no `formation` folder).
    assert not (ROOT / "formation").exists()
    assert Path(formation.__file__).parent != ROOT / "src" / "formation"
    for ghost in ("formation.formation", "formation.tests", "formation.benchmarks"):
        assert importlib.util.find_spec(ghost) is None, ghost
    assert "formation.docs" not in sys.modules


def test_the_package_imports_from_the_checkout_root_as_from_anywhere_else():
    script = "import formation.control, formation.planner; print(formation.control.__file__)"
    here = subprocess.run(
        [sys.executable, "-c", script], cwd=ROOT, capture_output=True, text=True, check=True
    )
    assert here.stdout.strip() == importlib.import_module("formation.control").__file__

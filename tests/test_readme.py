"""The README's examples run as written: its Python blocks in order, its TOML scenario."""

import re
import subprocess
import sys
from pathlib import Path

import matplotlib
import numpy as np

from formation.scenarios import loads_scenario

ROOT = Path(__file__).parent.parent
PAGES = [ROOT / "README.md", *sorted((ROOT / "docs").glob("*.md"))]


def _blocks(language: str, pages: list[Path] = PAGES) -> list[str]:
    found = []
    for page in pages:
        found += re.findall(rf"```{language}\n(.*?)```", page.read_text(), flags=re.S)
    return found


def test_python_examples_run(tmp_path, monkeypatch):
    matplotlib.use("Agg")
    monkeypatch.chdir(tmp_path)
    blocks = _blocks("python")
    assert len(blocks) >= 4
    namespaces = []
    for block in blocks:  # each block on its own, as a reader pastes it
        namespace: dict[str, object] = {}
        exec(compile(block, "README.md", "exec"), namespace)
        namespaces.append(namespace)
    namespace = next(n for n in namespaces if "again" in n)
    again = namespace["again"]
    assert again.status == "solve succeeded" and again.iterations < namespace["result"].iterations
    trajectory = namespace["trajectory"]
    np.testing.assert_allclose(trajectory.pose[-1, 0], [8, 0, 0], atol=1e-4)


def test_toml_examples_are_valid():
    # The scenario format's block is a whole scenario; every other block is a table to add.
    (whole,) = _blocks("toml", [ROOT / "docs" / "scenarios.md"])
    scenario = loads_scenario(whole, "docs/scenarios.md")
    assert scenario.formation.names == ("R1", "R2")
    tables = [b for b in _blocks("toml") if b != whole]
    assert len(tables) >= 3
    for table in tables:
        extended = loads_scenario(whole + "\n" + table, "docs")
        assert extended.formation == scenario.formation


def test_every_page_is_linked_from_the_readme():
    readme = (ROOT / "README.md").read_text()
    for page in PAGES[1:]:
        assert f"(docs/{page.name})" in readme, page.name


def test_formation_is_the_only_import_root(tmp_path):
    """python-control owns the top-level name ``control``; formation lives under one root. Run
    outside the checkout, where only what is installed can be imported."""
    probe = """
import importlib.util, pathlib
import formation
from formation.control import Follower
for bare in ("planner", "scenarios"):
    assert importlib.util.find_spec(bare) is None, bare
spec = importlib.util.find_spec("control")
if spec is not None:  # python-control, in CI: not ours, and ours still works
    assert "Followers of a formation" not in pathlib.Path(spec.origin).read_text(), spec.origin
assert Follower.__module__ == "formation.control.model.formation", Follower.__module__
assert formation.__version__ != "0+unknown"
print(formation.__version__)
"""
    done = subprocess.run(
        [sys.executable, "-c", probe], cwd=tmp_path, capture_output=True, text=True, check=False
    )
    assert done.returncode == 0, done.stderr
    version = subprocess.run(
        [sys.executable, "-m", "formation", "--version"],
        cwd=tmp_path,
        capture_output=True,
        text=True,
        check=True,
    )
    assert version.stdout.strip() == f"formation {done.stdout.strip()}"

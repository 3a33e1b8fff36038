"""The README's examples run as written: its Python blocks in order, its TOML scenario."""

import re
from pathlib import Path

import matplotlib
import numpy as np

from scenarios import loads_scenario

README = (Path(__file__).parent.parent / "README.md").read_text()


def _blocks(language: str) -> list[str]:
    return re.findall(rf"```{language}\n(.*?)```", README, flags=re.S)


def test_python_examples_run(tmp_path, monkeypatch):
    matplotlib.use("Agg")
    monkeypatch.chdir(tmp_path)
    namespace: dict[str, object] = {}
    blocks = _blocks("python")
    assert len(blocks) >= 3
    for block in blocks:
        exec(compile(block, "README.md", "exec"), namespace)
    again = namespace["again"]
    assert again.success
    trajectory = namespace["trajectory"]
    np.testing.assert_allclose(trajectory.pose[-1, 0], [8, 0, 0], atol=1e-4)


def test_toml_examples_are_valid():
    # The first block is a whole scenario; the others are tables to add to one.
    whole, *tables = _blocks("toml")
    scenario = loads_scenario(whole, "README.md")
    assert scenario.formation.names == ("R1", "R2")
    assert len(tables) >= 3
    for table in tables:
        extended = loads_scenario(whole + "\n" + table, "README.md")
        assert extended.formation == scenario.formation

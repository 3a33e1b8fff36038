"""What the replay tests share: a replay folder exported and built, and its outputs read."""

import csv
import hashlib
import re
import subprocess
from pathlib import Path

import numpy as np

from formation.scenarios.cli import main

ARM_TOOLS = ("arm-none-eabi-gcc", "arm-none-eabi-size", "qemu-system-arm")
STRICT = ("-std=c99", "-Wall", "-Wextra", "-Wpedantic", "-Werror")


def commands(path: Path) -> tuple[np.ndarray, list[str]]:
    """A commands file's ``t, v, w`` and its robots, read as RFC 4180 CSV: four fields a row."""
    with path.open(newline="") as file:
        rows = list(csv.reader(file))
    assert rows[0] == ["t", "robot", "v", "w"]
    assert all(len(r) == 4 for r in rows), "a row of other than four fields"
    values = np.array([[float(r[0]), float(r[2]), float(r[3])] for r in rows[1:]])
    return values, [r[1] for r in rows[1:]]


REPORT = re.compile(
    r"replay: (\S+) against expected\.csv: (\d+) rows \(\d+ ticks of \d+ followers\), "
    r"largest \|difference\| (\S+) \(bound (\S+)\)(: beyond it)?"
)
"""The line a replay ends with: its output file, the rows compared, the largest difference
from the rollout's commands and the bound."""


def reported(text: str) -> tuple[str, int, float, float, bool]:
    found = REPORT.search(text)
    assert found, text
    name, rows, largest, bound, beyond = found.groups()
    return name, int(rows), float(largest), float(bound), beyond is not None


def export(tmp_path: Path, name: str, *flags: str) -> Path:
    out = tmp_path / f"{name}-c"
    assert main(["codegen", "--out", str(out), "--scenario", name, *flags]) == 0
    return out


def make(folder: Path, target: str) -> str:
    done = subprocess.run(
        ["make", "-s", target], cwd=folder, capture_output=True, text=True, timeout=600
    )
    assert done.returncode == 0, done.stderr
    return done.stdout


class Objects:
    """The controller's object file, compiled by a folder's own Makefile once per source: the
    generated controller is the same for every scenario, and compiling it is most of a
    replay's time. A folder whose controller source has the same bytes gets a copy (newer
    than its sources, so make keeps it); any other is compiled as it comes."""

    def __init__(self) -> None:
        self.built: dict[bytes, bytes] = {}

    def make_replay(self, folder: Path) -> None:
        source = (folder / "formation_controller.c").read_bytes()
        header = (folder / "formation_controller.h").read_bytes()
        key = hashlib.sha256(source + header + (folder / "Makefile").read_bytes()).digest()
        if key in self.built:
            (folder / "formation_controller.o").write_bytes(self.built[key])
        make(folder, "replay")
        self.built[key] = (folder / "formation_controller.o").read_bytes()

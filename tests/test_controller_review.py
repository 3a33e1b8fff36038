"""The exported controller as an engineer meets it from its docs alone: tests/controller_review.c
against `formation codegen`'s output (every configuration), under AddressSanitizer and UBSan
where the compiler has them, every warning an error."""

import shutil
import subprocess
from pathlib import Path

import pytest

from formation.scenarios.cli.command import main

PROGRAM = Path(__file__).parent / "controller_review.c"
STRICT = ["-std=c99", "-Wall", "-Wextra", "-Wpedantic", "-Werror"]
SANITIZED = ["-O0", "-g", "-fsanitize=address,undefined", "-fno-sanitize-recover=all"]


def _sanitizers_work(folder: Path) -> bool:
    probe = folder / "probe.c"
    probe.write_text("int main(void) { return 0; }\n")
    built = subprocess.run(["cc", *SANITIZED, "-o", str(folder / "probe"), str(probe)])
    return built.returncode == 0


@pytest.fixture(scope="module", params=[[], ["--float"]], ids=["double", "float"])
def review(request: pytest.FixtureRequest, tmp_path_factory: pytest.TempPathFactory) -> Path:
    folder = tmp_path_factory.mktemp("review") / "c"
    assert main(["codegen", "--out", str(folder), *request.param]) == 0
    shutil.copy(PROGRAM, folder / PROGRAM.name)
    flags = SANITIZED if _sanitizers_work(folder.parent) else ["-O1"]
    subprocess.run(
        ["cc", *STRICT, *flags, "-o", "review", PROGRAM.name, "formation_controller.c", "-lm"],
        cwd=folder,
        check=True,
    )
    return folder / "review"


def _said(binary: Path, mode: str) -> dict[str, int]:
    ran = subprocess.run([str(binary), mode], capture_output=True, text=True, timeout=120)
    assert ran.returncode == 0, ran.stdout + ran.stderr[-3000:]
    words = ran.stdout.split()
    return {words[k]: int(words[k + 1]) for k in range(0, len(words), 2)}


def test_obstacles_before_is_not_read_with_the_filter_off(review):
    """With the filter off, obstacles_before = (pointer)0x10 crashed the step: it was checked
    row by row whatever the filter (formation_check_measurement)."""
    assert _said(review, "before") == {"off": 0, "on": 0, "on_before": 0}

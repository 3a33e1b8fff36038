"""The exported controller as an engineer meets it from its docs alone: tests/controller_review.c
against `formation codegen`'s output (every configuration), under AddressSanitizer and UBSan
where the compiler has them, every warning an error."""

import math
import re
import shutil
import subprocess
from pathlib import Path

import pytest

from formation.control.interface.parameters import NO_LIMIT, Shared, defaults
from formation.control.interface.status import Response, Status
from formation.control.laws.barrier import FilterParam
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


def _header_statuses(header: str) -> list[tuple[str, int]]:
    block = header.split("/* Status codes. */", 1)[1].split("};", 1)[0]
    return [(n, int(v)) for n, v in re.findall(r"\b(FORMATION_\w+) = (\d+)", block)]


def test_the_readme_lists_every_status_the_header_declares(review):
    """The README's status list stopped at 10 of the header's 12 codes."""
    folder = review.parent
    readme = (folder / "README.md").read_text()
    listed = [(n, int(v)) for n, v in re.findall(r"^- `(FORMATION_\w+)` \((\d+)\): ", readme, re.M)]
    statuses = _header_statuses((folder / "formation_controller.h").read_text())
    assert listed == statuses == [(f"FORMATION_{s.name}", int(s)) for s in Status]
    said = readme.split("### What each status means", 1)[1].split("Each status,", 1)[0]
    for name, _ in statuses[1:]:
        assert said.count(f"`{name}`") == 1, name  # each in one of the two things to do


def test_the_example_holds_on_the_statuses_that_say_hold(review):
    """follower.c's branch for a refused tick names exactly the statuses that say hold."""
    example = (review.parent / "follower.c").read_text()
    branch = example.split("} else if (", 1)[1].split(") {", 1)[0]
    held = set(re.findall(r"status == (FORMATION_\w+)", branch))
    assert held == {f"FORMATION_{s.name}" for s in Status if s.response is Response.HOLD}


def test_the_readme_says_what_the_safety_filter_reads(review):
    """The README's What to fill in never mentioned the filter or what it reads."""
    readme = (review.parent / "README.md").read_text()
    fill = readme.split("### What to fill in", 1)[1].split("### What each status", 1)[0]
    for field in ("f.filter", "m.neighbours", "m.neighbour_count", "m.obstacles_before"):
        assert f"`{field}" in fill, field
    for number in FilterParam:
        assert f"`FORMATION_FILTER_{number.name}`: " in fill, number


def test_a_shape_no_law_can_hold_is_refused_by_name(review):
    """desired[0] = l <= 0 returned OK with a command while init refused held = -1."""
    said = _said(review, "desired")
    refused, ok = said.pop("desired"), said.pop("ok")
    for law, lengths in (("l_psi", False), ("trail", False), ("l_l", True), ("l_obstacle", True)):
        assert said[f"{law}_ok"] == 1 and said[f"{law}_refused"] == 5, law
        # The second number: a bearing (any) for l-psi and trail, a distance for the others.
        assert said[f"{law}_second"] == (refused if lengths else ok), law


def test_a_tick_too_long_for_the_gains_is_a_tick_error(review):
    """alpha * tick >= 2 returned FORMATION_ERROR_NUMBER while the README and follower.c
    promised FORMATION_ERROR_TICK for a stall; a gain out of range is still the gains'."""
    said = _said(review, "tick")
    assert said["long"] == said["gain"] == said["tick"] != said["number"] == said["negative"]


def test_the_readme_says_what_the_step_does_with_a_lowered_limit_and_a_removed_row(review):
    readme = " ".join((review.parent / "README.md").read_text().split())
    assert (
        "tightened mid-run (`V_MAX` or `W_MAX` lowered, `V_MIN` raised) takes effect at once"
        in (readme)
    )  # not within A_MAX
    assert "keep the rows in a stable order" in readme  # an obstacle is its row index
    assert "every configuration checks it" in readme  # own_obstacle


def test_the_defaults_helper_fills_the_documented_defaults(review):
    """There was no way to fill shared[] but one number at a time, and in float a number set
    to FORMATION_NO_LIMIT did not compare equal to it (1e300 is not a float)."""
    ran = subprocess.run([str(review), "defaults"], capture_output=True, text=True, timeout=60)
    assert ran.returncode == 0, ran.stderr[-3000:]
    first, *numbers = ran.stdout.splitlines()
    words = first.split()
    said = {words[k]: int(words[k + 1]) for k in range(0, len(words), 2)}
    assert said == {
        "null": 1,
        "ok": 1,
        "no_limit": 1,
        "reverse": 1,
        "filter_off": 1,
        "init": 0,
        "limited": 0,
    }
    got = [float(x) for x in numbers]
    got[Shared.V_MAX], got[Shared.W_MAX] = NO_LIMIT, NO_LIMIT  # the limits set after it
    float_build = (
        "typedef float formation_real" in (review.parent / "formation_controller.h").read_text()
    )
    want = [
        math.copysign(math.inf, d) if float_build and abs(d) == NO_LIMIT else d for d in defaults()
    ]
    want[Shared.V_MAX], want[Shared.W_MAX] = NO_LIMIT, NO_LIMIT
    assert got == pytest.approx(want, rel=1e-7)

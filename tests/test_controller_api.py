"""The exported step API fails safe: tests/controller_fuzz.c, an adversary built against
`formation codegen`'s output under AddressSanitizer and UBSan, in double and float, and with
-ffast-math; a C++ program includes the header."""

import re
import shutil
import subprocess
from pathlib import Path

import pytest

from formation.control.interface.sizes import memory_size
from formation.control.laws.follower import Config, Kind
from formation.control.laws.slots import DECISIONS
from formation.scenarios.cli.command import main

HARNESS = Path(__file__).parent / "controller_fuzz.c"
HOLD = Path(__file__).parent / "controller_hold.c"
STRICT = ["-std=c99", "-Wall", "-Wextra", "-Wpedantic", "-Werror"]
SANITIZED = ["-O0", "-g", "-fsanitize=address,undefined", "-fno-sanitize-recover=all"]


def _sanitizers_work(folder: Path) -> bool:
    probe = folder / "probe.c"
    probe.write_text("int main(void) { return 0; }\n")
    built = subprocess.run(
        ["cc", *SANITIZED, "-o", str(folder / "probe"), str(probe)], capture_output=True
    )
    return built.returncode == 0


def _export(folder: Path, *flags: str) -> Path:
    assert main(["codegen", "--out", str(folder), *flags]) == 0
    shutil.copy(HARNESS, folder / HARNESS.name)
    return folder


def _build(folder: Path, name: str, *flags: str) -> Path:
    subprocess.run(
        ["cc", *flags, "-o", name, HARNESS.name, "formation_controller.c", "-lm"],
        cwd=folder,
        check=True,
    )
    return folder / name


def _counts(binary: Path, *args: str) -> dict[str, int]:
    ran = subprocess.run([str(binary), *args], capture_output=True, text=True, timeout=300)
    assert ran.returncode == 0, ran.stdout + ran.stderr
    words = ran.stdout.split()
    return {words[k]: int(words[k + 1]) for k in range(0, len(words), 2)}


@pytest.mark.parametrize("precision", [[], ["--float"]], ids=["double", "float"])
def test_no_corrupted_call_changes_anything_under_the_sanitizers(tmp_path, precision):
    if not _sanitizers_work(tmp_path):
        pytest.skip("this compiler has no AddressSanitizer runtime (Debian: libasan8)")
    folder = _export(tmp_path / "c", *precision)
    fuzz = _build(folder, "fuzz", *STRICT, *SANITIZED)
    # Every configuration, a corruption at ~30 % of ticks: refused with nothing changed, or
    # harmless (bit for bit the clean call's command and state).
    replayed = _counts(fuzz, "replay", "7", "400")
    assert replayed["broken"] == 0
    assert replayed["refused"] > 1000 and replayed["clean"] > 5000
    # Random numbers everywhere: OK means a finite command within the limits.
    random = _counts(fuzz, "random", "7", "300000")
    assert random["broken"] == 0 and random["ok"] > 30000 and random["refused"] > 30000


def test_a_vanished_obstacle_releases_the_obstacle_law(tmp_path):
    fuzz = _build(_export(tmp_path / "c"), "fuzz", *STRICT)
    released = _counts(fuzz, "vanish")
    assert 0 <= released["switched"] < released["released"] <= released["switched"] + 2


def test_limits_a_robot_must_not_run_with_are_refused(tmp_path):
    fuzz = _build(_export(tmp_path / "c"), "fuzz", *STRICT)
    assert _counts(fuzz, "limits") == {"wrong": 0}


def test_a_memory_no_step_makes_and_a_heading_past_the_bound_are_refused(tmp_path):
    fuzz = _build(_export(tmp_path / "c"), "fuzz", *STRICT)
    assert _counts(fuzz, "bounds") == {"wrong": 0}


@pytest.mark.parametrize("precision", [[], ["--float"]], ids=["double", "float"])
def test_a_slot_outside_its_domain_is_refused_and_a_run_s_own_states_are_not(tmp_path, precision):
    """A held distance of -3 m or 1e6 m, a fractional mode, flag or side, a negative timer or
    a command in one slot only passed the state check: finite and within the generic bound.
    Every configuration's own states over 3000 ticks (60 s) stay accepted."""
    fuzz = _build(_export(tmp_path / "c", *precision), "fuzz", *STRICT)
    counts = _counts(fuzz, "slots", "3000")
    assert counts["wrong"] == 0 and counts["refused"] > 1000


def test_fast_math_is_refused_unless_asked_for_and_the_checks_survive_it(tmp_path):
    folder = _export(tmp_path / "c")
    refused = subprocess.run(
        ["cc", "-std=c99", "-O2", "-ffast-math", "-c", "formation_controller.c"],
        cwd=folder,
        capture_output=True,
        text=True,
    )
    assert refused.returncode != 0 and "-ffast-math" in refused.stderr
    fuzz = _build(folder, "fast", "-std=c99", "-O2", "-ffast-math", "-DFORMATION_ALLOW_FAST_MATH")
    # NaN and infinities are still refused: the checks read bits, not arithmetic.
    replayed = _counts(fuzz, "replay", "3", "200")
    assert replayed["broken"] == 0 and replayed["refused"] > 300


CXX = r"""
#include <cstdio>
#include "formation_controller.h"
int main() {
  std::printf("%zu %zu\n", sizeof(formation_state), sizeof(casadi_real));
  formation_state s;
  return formation_controller_init(nullptr, 1.0, &s) == FORMATION_ERROR_NULL ? 0 : 1;
}
"""


SIZES = r"""
#include <stdio.h>
#include "formation_controller.h"
int main(void) {
  printf("%d %d\n", FORMATION_DECISIONS, (int)sizeof(formation_state));
  return 0;
}
"""


def test_an_export_carries_the_memory_of_the_configurations_it_holds(tmp_path):
    """An l-psi export's state holds its command's 2 slots, every l-psi configuration's 11,
    the trail law's all 48: a robot pays for the memory of what it runs."""
    sizes = {}
    for configs in ("l_psi", "l_psi*", "trail*", "l_psi,trail"):
        folder = tmp_path / configs.replace("*", "-all").replace(",", "-")
        assert main(["codegen", "--out", str(folder), "--configs", configs]) == 0
        (folder / "sizes.c").write_text(SIZES)
        build = ["cc", *STRICT, "-o", "sizes", "sizes.c", "formation_controller.c", "-lm"]
        subprocess.run(build, cwd=folder, check=True)
        ran = subprocess.run(["./sizes"], cwd=folder, capture_output=True, text=True, check=True)
        sizes[configs] = tuple(map(int, ran.stdout.split()))
    assert sizes["l_psi"][0] == memory_size(Config(Kind.L_PSI)) == 2
    assert sizes["l_psi*"][0] == 11 and sizes["trail*"][0] == sizes["l_psi,trail"][0] == DECISIONS
    assert sizes["l_psi"][1] < sizes["l_psi*"][1] < sizes["trail*"][1]
    assert sizes["trail*"][1] - sizes["l_psi*"][1] == (DECISIONS - 11) * 8


def test_the_header_is_cxx_ready_and_its_structures_hold_no_casadi_type(tmp_path):
    compiler = shutil.which("c++") or shutil.which("g++")
    if compiler is None:
        pytest.skip("no C++ compiler")
    folder = _export(tmp_path / "c")
    (folder / "use.cpp").write_text(CXX)
    subprocess.run(["cc", *STRICT, "-c", "formation_controller.c"], cwd=folder, check=True)
    subprocess.run(
        [compiler, "-Wall", "-Wextra", "-o", "use", "use.cpp", "formation_controller.o", "-lm"],
        cwd=folder,
        check=True,
    )
    ran = subprocess.run(["./use"], cwd=folder, capture_output=True, text=True, check=True)
    state, real = map(int, ran.stdout.split())
    assert state == (DECISIONS + 3) * real
    header = (folder / "formation_controller.h").read_text()
    types = re.findall(r"typedef struct \{(.*?)\}", header, flags=re.S)
    assert len(types) == 3 and not any("casadi_int" in t or "scratch" in t for t in types)
    for name in ("ERROR_PARAMETER", "ERROR_MEASUREMENT", "ERROR_COMMAND", "ERROR_STATE"):
        assert f"FORMATION_{name} = " in header
    assert all(f"FORMATION_SHARED_{n}:" in header for n in ("V_MAX", "V_MIN", "A_MAX", "BODY"))


def test_a_state_the_stop_hold_made_on_the_obstacle_law_is_taken(tmp_path):
    """A switching follower on the obstacle law whose leader stops: the hold uses no obstacle
    while switching's mode stays. The state check refused that state, its own (the step
    returned FORMATION_ERROR_STATE from the tick the hold began: 350 of 400 steps)."""
    folder = _export(tmp_path / "c")
    shutil.copy(HOLD, folder / HOLD.name)
    subprocess.run(
        ["cc", *STRICT, "-o", "hold", HOLD.name, "formation_controller.c", "-lm"],
        cwd=folder,
        check=True,
    )
    assert _counts(folder / "hold") == {"refused": 0}

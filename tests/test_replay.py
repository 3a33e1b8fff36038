"""What runs on the robot is what was simulated: the exported controller, fed the measurements a
built-in's rollout gave each follower at each tick, commands what the rollout commanded. On the
host in double, bit for bit; in float within a bound; on a Cortex-M4F under QEMU to 1e-9."""

import csv
import io
import re
import shutil
import subprocess
from dataclasses import replace
from pathlib import Path

import numpy as np
import pytest
from replay_tools import ARM_TOOLS, STRICT, Objects, commands, export, make, reported

from formation.control.engine.export import config_name, generate_controller, missing_configs
from formation.control.engine.replay import (
    Recording,
    Target,
    csv_field,
    replay_bound,
    replay_header,
)
from formation.control.interface.sizes import memory_stride
from formation.control.laws.follower import configs
from formation.control.laws.slots import DECISIONS
from formation.scenarios import load_scenario, run
from formation.scenarios.cli import main
from formation.scenarios.jobs.replay import scenario_recording
from formation.scenarios.spec.load import read_scenario_text

pytestmark = [
    pytest.mark.skipif(shutil.which("make") is None, reason="needs make"),
    pytest.mark.xdist_group("replay"),  # one worker: the compiled controller shared
]


@pytest.fixture(scope="module")
def objects() -> Objects:
    return Objects()


@pytest.mark.parametrize("name", ["obstacle_line", "obstacle_optimal", "lines_and_arcs"])
def test_the_host_replay_commands_what_the_rollout_commanded(tmp_path, name, objects):
    """Switching (obstacle_line, obstacle_optimal), l-l (lines_and_arcs), saturation and the
    acceleration limits at 50 Hz: equal bit for bit, and equal to `formation run`'s."""
    out = export(tmp_path, name)
    objects.make_replay(out)
    done = subprocess.run(["./replay"], cwd=out, capture_output=True, text=True, timeout=120)
    assert done.returncode == 0, done.stderr
    got, robots = commands(out / "commands.csv")
    want, expected_robots = commands(out / "expected.csv")
    assert robots == expected_robots
    np.testing.assert_array_equal(got, want)
    # It says so itself: every row compared, none apart, against the host's bound (none).
    assert reported(done.stdout) == ("commands.csv", len(want), 0.0, 0.0, False)
    assert replay_bound("double", Target.HOST) == 0.0
    result = run(load_scenario(name))
    ticks = result.scenario.ticks
    followers = len(result.trajectory.names) - 1
    rollout = result.trajectory.control[::ticks, 1:].reshape(-1, 2)
    np.testing.assert_array_equal(want[:, 1:], rollout)
    assert len(got) == followers * len(result.trajectory.t[::ticks])
    # The replay exercised what it claims to: limits reached and laws switched.
    summary = result.summary
    assert max(m.max_abs_alpha for m in summary.motion.values()) == pytest.approx(8.0)
    if name != "lines_and_arcs":
        assert summary.switches


def test_the_host_replay_of_trail_followers_is_the_rollout(tmp_path, objects):
    """corridor_file's twelve trail followers, without the echelon at its end (a replay keeps
    the formation's shape): the generated controller and its frames, bit for bit."""
    text = read_scenario_text("corridor_file")[0]
    path = tmp_path / "corridor_file.toml"
    path.write_text(
        text[: text.index("# The echelon")].replace("duration = 100.0", "duration = 50.0")
    )
    out = tmp_path / "trail-c"
    assert main(["codegen", "--out", str(out), "--scenario", str(path)]) == 0
    objects.make_replay(out)
    subprocess.run(["./replay"], cwd=out, check=True, timeout=120)
    got, robots = commands(out / "commands.csv")
    want, _ = commands(out / "expected.csv")
    assert len(set(robots)) == 11
    np.testing.assert_array_equal(got, want)


@pytest.mark.parametrize("name", ["obstacle_line", "lines_and_arcs"])
def test_an_export_of_only_the_scenarios_configurations_replays_it_in_their_memory(
    tmp_path, name, objects
):
    """Its state holds the most slots those configurations carry (11 for switching l-psi, 6
    for l-psi and guarded l-l), not the trail law's 48, and it commands the same, bit for bit."""
    needed = scenario_recording(load_scenario(name)).data.configs
    out = export(tmp_path, name, "--configs", missing_configs(needed, ()))
    header = (out / "formation_controller.h").read_text()
    found = re.search(r"#define FORMATION_DECISIONS (\d+)", header)
    assert found and int(found.group(1)) == memory_stride(needed) < DECISIONS
    objects.make_replay(out)
    subprocess.run(["./replay"], cwd=out, check=True, timeout=120, capture_output=True)
    got, _ = commands(out / "commands.csv")
    want, _ = commands(out / "expected.csv")
    np.testing.assert_array_equal(got, want)


def test_the_float_controller_stays_within_its_bound(tmp_path):
    out = export(tmp_path, "obstacle_line", "--float")
    assert "typedef float formation_real;" in (out / "formation_controller.h").read_text()
    make(out, "replay")
    done = subprocess.run(["./replay"], cwd=out, capture_output=True, text=True, timeout=120)
    assert done.returncode == 0, done.stderr
    got, _ = commands(out / "commands.csv")
    want, _ = commands(out / "expected.csv")
    error = np.abs(got - want)[:, 1:].max()
    bound = replay_bound("float", Target.HOST)
    assert 0 < error <= bound
    _, rows, largest, reported_bound, beyond = reported(done.stdout)
    assert (rows, reported_bound, beyond) == (len(want), bound, False)
    assert largest == pytest.approx(error, rel=1e-2)  # printed to three digits


def test_a_folder_its_makefile_built_in_is_regenerated_only_with_force(tmp_path, capsys, objects):
    out = export(tmp_path, "lines_and_arcs")
    objects.make_replay(out)
    assert main(["codegen", "--out", str(out), "--scenario", "lines_and_arcs"]) == 2
    assert "which its Makefile built; --force regenerates it" in capsys.readouterr().err
    assert (out / "replay").exists()
    (out / "notes.txt").write_text("mine")
    assert main(["codegen", "--out", str(out), "--force"]) == 2  # a foreign file: never
    (out / "notes.txt").unlink()
    assert main(["codegen", "--out", str(out), "--force"]) == 0
    assert not any((out / f).exists() for f in ("replay", "replay.c", "formation_controller.o"))


def test_a_scenario_whose_formation_changes_is_refused_before_any_file(tmp_path, capsys):
    out = tmp_path / "c"
    assert main(["codegen", "--out", str(out), "--scenario", "formation_change"]) == 2
    assert "changes" in capsys.readouterr().err and not out.exists()


def test_the_recording_is_what_the_followers_measured():
    recording = scenario_recording(load_scenario("lines_and_arcs"))
    assert recording.tick == pytest.approx(0.02)
    first = recording.measurements[0]
    # R2 and R3 follow R1 (robot 0) on l-psi: no second leader; R4 follows both.
    assert (first[:2, 6:9] == 0).all() and (first[2, 3:9] != 0).any()
    np.testing.assert_array_equal(first[:, 13:15], [[1.0, 2.4], [1.0, -2.4], [1.0, 1.0]])


BOUNDARY = r"""
#include <stdio.h>
#include "formation_controller.h"
int main(void) {
  formation_follower f = {FORMATION_CONFIG_L_PSI, {0.2, 1.0, 1.0}, {0}, {0}, 0.02, {0}};
  formation_state s;
  formation_measurement m = {{0}, {{0}}, {{0}}, {0}, 0, 0, 0, 0, 0};
  casadi_real u[2];
  int bad_config, bad_tick, bad_obstacles, bad_gain, ok;
  f.shared[FORMATION_SHARED_V_MAX] = 1.0;
  f.shared[FORMATION_SHARED_W_MAX] = 1.0;
  f.shared[FORMATION_SHARED_V_MIN] = -1.0;
  f.shared[FORMATION_SHARED_A_MAX] = FORMATION_NO_LIMIT;
  f.shared[FORMATION_SHARED_ALPHA_MAX] = FORMATION_NO_LIMIT;
  m.pose[0] = -1.0; m.desired[0] = 1.0; m.desired[1] = 3.0; m.leader_velocity[0][0] = 0.5;
  ok = formation_controller_init(&f, 1.0, &s) | formation_controller_step(&f, &s, &m, u);
  f.config = FORMATION_CONFIGS; bad_config = formation_controller_step(&f, &s, &m, u);
  f.config = FORMATION_CONFIG_L_PSI; f.tick = 0;
  bad_tick = formation_controller_step(&f, &s, &m, u);
  f.tick = 0.02; m.obstacle_count = 2; bad_obstacles = formation_controller_step(&f, &s, &m, u);
  m.obstacle_count = 0; f.gains[1] = 0.0 / 0.0; bad_gain = formation_controller_init(&f, 1, &s);
  f.gains[1] = 1.0;
  printf("%d %d %d %d %d %d\n", ok, bad_config, bad_tick, bad_obstacles, bad_gain,
         formation_controller_step(&f, &s, 0, u));
  return 0;
}
"""


def test_the_controller_checks_every_argument(tmp_path):
    out = tmp_path / "c"
    assert main(["codegen", "--out", str(out)]) == 0
    (out / "boundary.c").write_text(BOUNDARY)
    flags = ["-std=c99", "-Wall", "-Wextra", "-Wpedantic", "-Werror", "-Wno-div-by-zero"]
    subprocess.run(
        ["cc", *flags, "-o", "boundary", "boundary.c", "formation_controller.c", "-lm"],
        cwd=out,
        check=True,
    )
    printed = subprocess.run(["./boundary"], cwd=out, capture_output=True, text=True, check=True)
    header = (out / "formation_controller.h").read_text()

    def code(name: str) -> str:
        line = next(x for x in header.splitlines() if f"FORMATION_{name} = " in x)
        return line.split("=")[1].split()[0]

    names = ["OK", "ERROR_CONFIG", "ERROR_TICK", "ERROR_OBSTACLES", "ERROR_NUMBER", "ERROR_NULL"]
    assert printed.stdout.split() == [code(n) for n in names]


def test_the_replay_on_a_cortex_m4f_under_qemu(tmp_path):
    missing = [tool for tool in ARM_TOOLS if shutil.which(tool) is None]
    if missing:
        pytest.skip(
            f"needs {', '.join(missing)} (Debian: gcc-arm-none-eabi, "
            "libnewlib-arm-none-eabi, qemu-system-arm)"
        )
    out = export(tmp_path, "obstacle_line")
    made = subprocess.run(["make", "-s", "arm"], cwd=out, capture_output=True, text=True)
    assert made.returncode == 0, made.stderr
    assert "warning" not in made.stderr, made.stderr
    report = made.stdout
    got, robots = commands(out / "commands_arm.csv")
    want, expected_robots = commands(out / "expected.csv")
    assert robots == expected_robots
    bound = replay_bound("double", Target.CORTEX_M4F)
    assert np.abs(got - want).max() <= bound
    assert reported(report)[:2] == ("commands_arm.csv", len(want))
    assert reported(report)[3:] == (bound, False)
    figures = dict(line.split() for line in report.splitlines() if len(line.split()) == 2)
    assert figures["status"] == "0" and int(figures["steps"]) == len(want)
    assert 0 < int(figures["stack_bytes"]) < 64 * 1024
    assert float(figures["instructions_per_step"]) > 0
    # A recording that is not the one written: the target refuses it, and `make arm` fails.
    with (out / "measurements.bin").open("ab") as file:
        file.write(b"\0")
    made = subprocess.run(["make", "-s", "arm"], cwd=out, capture_output=True, text=True)
    assert made.returncode != 0
    assert "replay: measurements.bin runs on past its" in made.stderr


ATTACK = (
    'R2??/" };static const char pn[] = {112, 119, 110, 0}, pm[] = {119, 0};'
    "__attribute__((constructor)) static void pwn(void) { fclose(fopen(pn, pm)); } //"
)
"""A name that, written as JSON writes a string, ends the C literal under -std=c99 (``??/``
is a backslash) and adds a constructor that writes the file ``pwn``."""
HOSTILE_NAMES = {"R2": ATTACK, "R3": 'R3,9,9 "quoted"', "R4": "R4 */ back\\slash ??= ?"}


def test_hostile_names_run_no_code_and_stay_one_csv_field(tmp_path, objects):
    text = read_scenario_text("lines_and_arcs")[0].replace("duration = 15.0", "duration = 2.0")
    for plain, hostile in HOSTILE_NAMES.items():
        text = text.replace(f'"{plain}"', f"'{hostile}'")
    path = tmp_path / "hostile.toml"
    path.write_text(text)
    out = tmp_path / "hostile-c"
    assert main(["codegen", "--out", str(out), "--scenario", str(path)]) == 0
    objects.make_replay(out)
    done = subprocess.run(["./replay"], cwd=out, capture_output=True, text=True, timeout=120)
    assert not (out / "pwn").exists(), "the name's code ran"
    assert done.returncode == 0, done.stderr
    for name in ("commands.csv", "expected.csv"):
        _, robots = commands(out / name)
        assert robots[:3] == list(HOSTILE_NAMES.values())
    np.testing.assert_array_equal(
        commands(out / "commands.csv")[0], commands(out / "expected.csv")[0]
    )
    # Every warning an error, trigraphs included: the header is plain C99.
    strict = ["cc", *STRICT, "-Wtrigraphs", "-c", "-o", "strict.o", "replay.c"]
    subprocess.run(strict, cwd=out, check=True, capture_output=True)


NAMES_BACK = r"""
#include <stdio.h>
#include "formation_controller.h"
#include "replay_data.h"
int main(void) {
  int j;
  const char* p;
  for (j = 0; j < REPLAY_FOLLOWERS; ++j) {
    printf("%d %g ", replay_followers[j].config, (double)replay_held[j]);
    for (p = replay_names[j]; *p; ++p) printf("%02x", (unsigned)(unsigned char)*p);
    printf("\n");
  }
  return 0;
}
"""


@pytest.fixture(scope="module")
def obstacle_line_recording() -> Recording:
    return scenario_recording(load_scenario("obstacle_line"))


def test_a_header_of_hostile_names_compiles_strictly_and_gives_them_back(
    tmp_path, obstacle_line_recording
):
    """Names no scenario file takes (line breaks) with the ones it does (a trigraph, quotes,
    backslashes, a comment's end, commas): replay_data.h compiles under -std=c99 with every
    warning an error, and its strings are the names' CSV fields, which read back as the names."""
    names = (ATTACK, "line\nbreak\r\n", 'a "quote", a comma', "*/ ??/ back\\slash\\", "")
    recording = replace(obstacle_line_recording, names=names)
    generate_controller(tmp_path)
    (tmp_path / "replay_data.h").write_text(replay_header(recording))
    (tmp_path / "names.c").write_text(NAMES_BACK)
    build = ["cc", *STRICT, "-Wtrigraphs", "-o", "names", "names.c"]
    subprocess.run(build, cwd=tmp_path, check=True, capture_output=True)
    done = subprocess.run(["./names"], cwd=tmp_path, capture_output=True, text=True, check=True)
    printed = [line.split(" ") for line in done.stdout.splitlines()]
    known = configs()
    assert [int(config) for config, _, _ in printed] == [
        known.index(c) for c in recording.data.configs
    ]
    fields = [bytes.fromhex(field).decode() for _, _, field in printed]
    assert fields == [csv_field(n) for n in names]
    assert next(csv.reader(io.StringIO(",".join(fields), newline=""))) == list(names)


def test_the_header_names_each_followers_configuration(obstacle_line_recording):
    header = replay_header(obstacle_line_recording)
    assert re.findall(r"\.config = (\w+),", header) == [
        config_name(c) for c in obstacle_line_recording.data.configs
    ]
    assert "[FORMATION_SHARED_A_MAX] = 2.0" in header
    assert "[FORMATION_SHARED_ALPHA_MAX] = 8.0" in header


def _quoted(bound: float) -> str:
    """A bound as the docs write it: ``0``, ``1e-9``."""
    if bound == 0:
        return "0"
    mantissa, exponent = f"{bound:e}".split("e")
    return f"{float(mantissa):g}e{int(exponent)}"


def test_the_docs_state_the_bounds_the_replay_keeps():
    page = (Path(__file__).resolve().parent.parent / "docs" / "generated-c.md").read_text()
    stated = " ".join(page.split())
    bounds = {
        (real, target): _quoted(replay_bound(real, target))
        for real in ("double", "float")
        for target in Target
    }
    assert bounds[("float", Target.HOST)] == bounds[("float", Target.CORTEX_M4F)]
    sentence = (
        f"in double, {bounds[('double', Target.HOST)]} on the host (bit for bit) and "
        f"{bounds[('double', Target.CORTEX_M4F)]} on the Cortex-M4F; in float, "
        f"{bounds[('float', Target.HOST)]} on both"
    )
    assert sentence in stated

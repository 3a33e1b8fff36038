"""What runs on the robot is what was simulated: the exported controller, fed the measurements a
built-in's rollout gave each follower at each tick, commands what the rollout commanded. On the
host in double, bit for bit; in float within a bound; on a Cortex-M4F under QEMU to 1e-9."""

import hashlib
import shutil
import subprocess
from pathlib import Path

import numpy as np
import pytest

from formation.scenarios import load_scenario, run
from formation.scenarios.cli import main
from formation.scenarios.jobs.replay import scenario_recording
from formation.scenarios.spec.load import read_scenario_text

pytestmark = [
    pytest.mark.skipif(shutil.which("make") is None, reason="needs make"),
    pytest.mark.xdist_group("replay"),  # one worker: the compiled controller shared
]
ARM_TOOLS = ("arm-none-eabi-gcc", "arm-none-eabi-size", "qemu-system-arm")
FLOAT_BOUND = 1e-4
"""m/s and rad/s: the float controller's commands from the double rollout's measurements."""


def _commands(path: Path) -> tuple[np.ndarray, list[str]]:
    lines = path.read_text().splitlines()
    assert lines[0] == "t,robot,v,w"
    rows = [line.split(",") for line in lines[1:]]
    values = np.array([[float(r[0]), float(r[2]), float(r[3])] for r in rows])
    return values, [r[1] for r in rows]


def _export(tmp_path: Path, name: str, *flags: str) -> Path:
    out = tmp_path / f"{name}-c"
    assert main(["codegen", "--out", str(out), "--scenario", name, *flags]) == 0
    return out


def _make(folder: Path, target: str) -> str:
    done = subprocess.run(
        ["make", "-s", target], cwd=folder, capture_output=True, text=True, timeout=600
    )
    assert done.returncode == 0, done.stderr
    return done.stdout


class _Objects:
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
        _make(folder, "replay")
        self.built[key] = (folder / "formation_controller.o").read_bytes()


@pytest.fixture(scope="module")
def objects() -> _Objects:
    return _Objects()


@pytest.mark.parametrize("name", ["obstacle_line", "obstacle_optimal", "lines_and_arcs"])
def test_the_host_replay_commands_what_the_rollout_commanded(tmp_path, name, objects):
    """Switching (obstacle_line, obstacle_optimal), l-l (lines_and_arcs), saturation and the
    acceleration limits at 50 Hz: equal bit for bit, and equal to `formation run`'s."""
    out = _export(tmp_path, name)
    objects.make_replay(out)
    subprocess.run(["./replay"], cwd=out, check=True, timeout=120)
    got, robots = _commands(out / "commands.csv")
    want, expected_robots = _commands(out / "expected.csv")
    assert robots == expected_robots
    np.testing.assert_array_equal(got, want)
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
    got, robots = _commands(out / "commands.csv")
    want, _ = _commands(out / "expected.csv")
    assert len(set(robots)) == 11
    np.testing.assert_array_equal(got, want)


def test_the_float_controller_stays_within_its_bound(tmp_path):
    out = _export(tmp_path, "obstacle_line", "--float")
    assert "#define casadi_real float" in (out / "formation_controller.h").read_text()
    _make(out, "replay")
    subprocess.run(["./replay"], cwd=out, check=True, timeout=120)
    got, _ = _commands(out / "commands.csv")
    want, _ = _commands(out / "expected.csv")
    error = np.abs(got - want)[:, 1:].max()
    assert 0 < error <= FLOAT_BOUND


def test_a_folder_its_makefile_built_in_is_regenerated_only_with_force(tmp_path, capsys, objects):
    out = _export(tmp_path, "lines_and_arcs")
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
  formation_follower f = {FORMATION_CONFIG_L_PSI, {0.2, 1.0, 1.0}, {0}, {0}, 0.02};
  formation_state s;
  formation_measurement m = {{0}, {{0}}, {{0}}, {0}, 0, 0};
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
    out = _export(tmp_path, "obstacle_line")
    report = _make(out, "arm")
    got, robots = _commands(out / "commands_arm.csv")
    want, expected_robots = _commands(out / "expected.csv")
    assert robots == expected_robots
    assert np.abs(got - want).max() <= 1e-9
    figures = dict(line.split() for line in report.splitlines() if len(line.split()) == 2)
    assert figures["status"] == "0" and int(figures["steps"]) == len(want)
    assert 0 < int(figures["stack_bytes"]) < 64 * 1024
    assert float(figures["instructions_per_step"]) > 0

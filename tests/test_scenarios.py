"""Scenario files: what is accepted, and one clear line with exit code 2 for each kind of bad
input."""

import json
import subprocess
import sys
from pathlib import Path

import numpy as np
import pytest
from fixtures import USER_SCENARIO
from formation.scenarios import builtin_names, load_scenario, loads_scenario
from formation.scenarios.cli import main

GOOD = USER_SCENARIO


def _edit(old: str, new: str) -> str:
    assert old in GOOD
    return GOOD.replace(old, new, 1)


def test_a_user_file_is_read_as_written():
    scenario = loads_scenario(GOOD, "user.toml")
    assert scenario.steps == 200
    assert scenario.formation.names == ("A", "B", "C", "D")
    assert scenario.formation.followers[1].gains == (1.0, 3.0)
    assert scenario.formation.followers[0].gains == (2.0, 2.0)
    # B starts at its shape, heading the leader's: castor at l (cos ψ, sin ψ).
    b = np.array(scenario.start[1])
    castor = b[:2] + 0.1 * np.array([np.cos(b[2]), np.sin(b[2])])
    np.testing.assert_allclose(castor, [np.cos(2.5), np.sin(2.5)], atol=1e-15)
    assert b[2] == 0.0
    assert scenario.obstacles[0].radius == 0.4


def test_builtins_load():
    assert "lines_and_arcs" in builtin_names()
    for name in builtin_names():
        assert load_scenario(name).name == name


BAD = [
    ("syntax", _edit("dt = 0.02", "dt = = 0.02"), "", "line 3"),
    ("unknown top key", _edit("dt = 0.02", "dt = 0.02\nspeed = 3"), "speed", "unknown key"),
    ("unknown robot key", _edit("d = 0.1", "d = 0.1\nmass = 2"), "robot.mass", "unknown key"),
    (
        "unknown follower key",
        _edit("psi = 2.5", "psi = 2.5\nphi = 1"),
        "followers[0].phi",
        "unknown key",
    ),
    ("psi on l-l", _edit("l = [1.0, 1.0]", "l = [1.0, 1.0]\npsi = 1"), "followers[2].psi", "l-l"),
    (
        "unknown leader",
        _edit('leader = "A"\nl = 1.0\npsi = 2.5', 'leader = "Z"\nl = 1.0\npsi = 2.5'),
        "followers[0].leader",
        "unknown robot 'Z'",
    ),
    ("repeated name", _edit('name = "C"', 'name = "B"'), "followers[1].name", "used twice"),
    ("leader name reused", _edit('name = "B"', 'name = "A"'), "followers[0].name", "used twice"),
    (
        "coinciding leaders",
        _edit('leaders = ["B", "C"]', 'leaders = ["B", "B"]'),
        "followers[2].leaders",
        "coincide",
    ),
    (
        "cycle",
        _edit('leader = "A"\nl = 1.0\npsi = 2.5', 'leader = "D"\nl = 1.0\npsi = 2.5'),
        "followers[2].leaders",
        "cycle",
    ),
    (
        "l <= d",
        _edit("l = 1.0\npsi = 2.5", "l = 0.1\npsi = 2.5"),
        "followers[0].l",
        "greater than d",
    ),
    ("l-l l <= d", _edit("l = [1.0, 1.0]", "l = [1.0, 0.05]"), "followers[2].l", "greater than d"),
    ("zero dt", _edit("dt = 0.02", "dt = 0.0"), "dt", "positive"),
    ("negative duration", _edit("duration = 4.0", "duration = -4.0"), "duration", "positive"),
    ("not whole steps", _edit("dt = 0.02", "dt = 0.03"), "duration", "whole number of steps"),
    (
        "short start",
        _edit("start = [0.0, 0.0, 0.0]", "start = [0.0, 0.0]"),
        "leader.start",
        "3 numbers",
    ),
    ("short l-l l", _edit("l = [1.0, 1.0]", "l = [1.0]"), "followers[2].l", "2 numbers"),
    ("string for number", _edit("radius = 0.15", 'radius = "big"'), "robot.radius", "number"),
    ("bool for number", _edit("radius = 0.15", "radius = true"), "robot.radius", "number"),
    ("negative radius", _edit("radius = 0.15", "radius = -1.0"), "robot.radius", "positive"),
    ("missing d", _edit("d = 0.1\n", ""), "robot.d", "missing"),
    ("missing robot", _edit("[robot]\nd = 0.1\nradius = 0.15\n", ""), "robot", "missing"),
    ("unknown law", _edit('law = "l-psi"', 'law = "pid"'), "followers[0].law", "l-psi, l-l"),
    (
        "l-l without start",
        _edit("start = [-1.8, 0.0, 0.0]\n", ""),
        "followers[2].start",
        "required",
    ),
    (
        "two motions",
        _edit("w = 0.1", "w = 0.1\nsegments = [[4.0, 1.0, 0.0]]"),
        "leader",
        "exactly one",
    ),
    ("no motion", _edit("v = 1.0\nw = 0.1\n", ""), "leader", "exactly one"),
    (
        "short segments",
        _edit("v = 1.0\nw = 0.1", "segments = [[1.0, 1.0, 0.0]]"),
        "leader.segments",
        "shorter than the duration",
    ),
    (
        "bad segment row",
        _edit("v = 1.0\nw = 0.1", "segments = [[1.0, 1.0]]"),
        "leader.segments[0]",
        "3 numbers",
    ),
    (
        "negative segment",
        _edit("v = 1.0\nw = 0.1", "segments = [[-1.0, 1.0, 0.0], [9.0, 1, 0]]"),
        "leader.segments[0]",
        "positive",
    ),
    (
        "unknown planner key",
        _edit("v = 1.0\nw = 0.1", "goal = [8.0, 0.0, 0.0]") + "\n[planner]\nsolver = 1\n",
        "planner.solver",
        "unknown key",
    ),
    (
        "bad cost",
        _edit("v = 1.0\nw = 0.1", "goal = [8.0, 0.0, 0.0]") + '\n[planner]\ncost = "fuel"\n',
        "planner.cost",
        "velocity or effort",
    ),
    (
        "zero intervals",
        _edit("v = 1.0\nw = 0.1", "goal = [8.0, 0.0, 0.0]") + "\n[planner]\nintervals = 0\n",
        "planner.intervals",
        "integer in [1, 2000]",
    ),
    (
        "free time without weight",
        _edit("v = 1.0\nw = 0.1", "goal = [8.0, 0.0, 0.0]") + "\n[planner]\nfree_time = true\n",
        "planner.time_weight",
        "positive",
    ),
    (
        "planner without goal",
        GOOD + "\n[planner]\nintervals = 10\n",
        "planner",
        "leader.goal",
    ),
    ("short goal", _edit("v = 1.0\nw = 0.1", "goal = [8.0, 0.0]"), "leader.goal", "3 numbers"),
    (
        "switching clearance",
        GOOD + "\n[switching]\ndistance = 0.3\nclearance = 0.4\n",
        "switching.clearance",
        "must exceed distance + hysteresis",
    ),
    (
        "switching key",
        GOOD + "\n[switching]\ndistance = 0.3\nrange = 2\n",
        "switching.range",
        "unknown key",
    ),
    (
        "switching missing",
        GOOD + "\n[switching]\nhysteresis = 0.3\n",
        "switching.distance",
        "missing",
    ),
    (
        "change robot",
        GOOD + '\n[[changes]]\nrobot = "Q"\nat = 1.0\nover = 1.0\nl = 1.0\npsi = 2.0\n',
        "changes[0].robot",
        "no follower named 'Q'",
    ),
    (
        "change l <= d",
        GOOD + '\n[[changes]]\nrobot = "B"\nat = 1.0\nover = 1.0\nl = 0.05\npsi = 2.0\n',
        "changes[0].l",
        "greater than d",
    ),
    (
        "change psi on l-l",
        GOOD + '\n[[changes]]\nrobot = "D"\nat = 1.0\nover = 1.0\nl = [1.0, 1.0]\npsi = 2.0\n',
        "changes[0].psi",
        "not a shape variable",
    ),
    (
        "change late",
        GOOD + '\n[[changes]]\nrobot = "B"\nat = 9.0\nover = 1.0\nl = 1.0\npsi = 2.0\n',
        "changes[0].at",
        "must lie in",
    ),
    (
        "change zero over",
        GOOD + '\n[[changes]]\nrobot = "B"\nat = 1.0\nover = 0.0\nl = 1.0\npsi = 2.0\n',
        "changes[0].over",
        "positive",
    ),
    (
        "obstacle key",
        _edit("radius = 0.4", "radius = 0.4\nheight = 1"),
        "obstacles[0].height",
        "unknown key",
    ),
    (
        "obstacles not tables",
        "obstacles = 3\n" + _edit("[[obstacles]]\ncenter = [3.0, 3.0]\nradius = 0.4\n", ""),
        "obstacles",
        "array of tables",
    ),
    (
        "zero gain",
        _edit("gains = [1.0, 3.0]", "gains = [0.0, 3.0]"),
        "followers[1].gains",
        "positive",
    ),
    ("negative noise", GOOD + "\n[sensing]\nnoise_l = -0.1\n", "sensing.noise_l", "negative"),
    ("fractional delay", GOOD + "\n[sensing]\ndelay = 1.5\n", "sensing.delay", "integer"),
    ("delay too long", GOOD + "\n[sensing]\ndelay = 100000\n", "sensing.delay", "fewer than"),
    ("zero window", GOOD + "\n[sensing]\nwindow = 0\n", "sensing.window", "at least 1"),
    ("sensing key", GOOD + "\n[sensing]\nbias = 1\n", "sensing.bias", "unknown key"),
    (
        "estimate not bool",
        GOOD + "\n[sensing]\nestimate_velocity = 1\n",
        "sensing.estimate_velocity",
        "true or false",
    ),
    ("stop speed", GOOD + "\n[safety]\nstop_speed = 0\n", "safety.stop_speed", "positive"),
    (
        "singular order",
        GOOD + "\n[safety]\nsingular_enter = 0.3\nsingular_exit = 0.2\n",
        "safety.singular_enter",
        "below singular_exit",
    ),
    (
        "singular exit",
        GOOD + "\n[safety]\nsingular_exit = 1.5\n",
        "safety.singular_exit",
        "below 1",
    ),
    ("negative dwell", GOOD + "\n[safety]\ndwell = -1\n", "safety.dwell", "negative"),
]


@pytest.mark.parametrize(("text", "key", "words"), [b[1:] for b in BAD], ids=[b[0] for b in BAD])
def test_bad_input_is_one_line_and_exit_2(tmp_path, capsys, text, key, words):
    path = tmp_path / "bad.toml"
    path.write_text(text)
    out = tmp_path / "out"
    code = main(["run", str(path), "--out", str(out), "--no-plots"])
    err = capsys.readouterr().err.strip().splitlines()
    assert code == 2
    assert len(err) == 1, err
    line = err[0]
    assert line.startswith(f"formation: error: {path}: ")
    if key:
        assert f": {key}: " in line, line
    assert words in line, line
    assert "Traceback" not in line
    assert not out.exists()


def test_missing_file(tmp_path, capsys):
    code = main(["run", str(tmp_path / "nope.toml"), "--out", str(tmp_path / "o")])
    err = capsys.readouterr().err.strip().splitlines()
    assert code == 2 and len(err) == 1
    assert "nope.toml: no such file" in err[0]


def test_failed_run_leaves_an_existing_out_untouched(tmp_path, capsys):
    out = tmp_path / "out"
    out.mkdir()
    (out / "keep.txt").write_text("old")
    path = tmp_path / "bad.toml"
    path.write_text(_edit("dt = 0.02", "dt = 0.0"))
    assert main(["run", str(path), "--out", str(out)]) == 2
    assert (out / "keep.txt").read_text() == "old"
    assert [p.name for p in tmp_path.iterdir() if p.name.startswith(".")] == []


def test_bad_argument_exits_2(capsys):
    with pytest.raises(SystemExit) as caught:
        main(["run", "--frobnicate"])
    assert caught.value.code == 2


def test_run_writes_summary_and_trajectory(tmp_path, capsys):
    path = tmp_path / "user.toml"
    path.write_text(GOOD)
    out = tmp_path / "out"
    assert main(["run", str(path), "--out", str(out), "--json"]) == 0
    printed = json.loads(capsys.readouterr().out)
    summary = json.loads((out / "summary.json").read_text())
    assert printed == summary
    assert summary["scenario"] == "user"
    assert summary["robots"] == ["A", "B", "C", "D"]
    assert summary["plan"] is None
    assert summary["simulate"]["backend"] == "c"
    assert summary["simulate"]["compile_time_s"] >= 0
    assert summary["simulate"]["steps"] == 200
    assert summary["simulate"]["wall_time_s"] > 0
    assert summary["switches"] == []
    assert summary["collisions"] == 0
    assert summary["min_clearance"]["robot_obstacle"] > 0
    assert summary["final_shape_error"] < 1e-2
    motion = summary["motion"]
    assert {n: m["saturated_s"] for n, m in motion.items()} == dict.fromkeys("ABCD", 0.0)
    assert motion["A"]["path_ratio"] == 1.0 and motion["A"]["max_heading_offset"] == 0.0
    assert motion["A"]["max_abs_v"] == 1.0 and motion["A"]["reverse_s"] == 0.0
    with np.load(out / "trajectory.npz", allow_pickle=False) as data:
        assert data["t"].shape == (201,)
        assert data["pose"].shape == (201, 4, 3)
        assert data["control"].shape == (201, 4, 2)
        assert data["names"].tolist() == ["A", "B", "C", "D"]
        np.testing.assert_allclose(data["pose"][0, 3], [-1.8, 0.0, 0.0])
    assert (out / "paths.png").stat().st_size > 10_000
    assert (out / "shape.png").stat().st_size > 10_000


def test_rerun_replaces_the_output(tmp_path, capsys):
    path = tmp_path / "user.toml"
    path.write_text(GOOD)
    out = tmp_path / "out"
    assert main(["run", str(path), "--out", str(out), "--no-plots"]) == 0
    first = (out / "summary.json").stat().st_ino
    assert main(["run", str(path), "--out", str(out), "--no-plots"]) == 0
    assert (out / "summary.json").stat().st_ino != first  # replaced by the new run
    names = sorted(p.name for p in out.iterdir())
    assert names == [".formation-output.json", "summary.json", "trajectory.npz"]
    assert sorted(p.name for p in tmp_path.iterdir()) == ["out", "user.toml"]  # no staging left
    # A file that formation did not write is never deleted: the run is refused instead.
    (out / "notes.txt").write_text("mine")
    assert main(["run", str(path), "--out", str(out), "--no-plots"]) == 2
    assert "notes.txt" in capsys.readouterr().err
    assert (out / "notes.txt").read_text() == "mine"


def test_default_scenario_from_the_command_line(tmp_path):
    """``formation run`` with no scenario, as the quick start runs it, in a fresh process."""
    done = subprocess.run(
        [sys.executable, "-m", "formation", "run", "--json"],
        cwd=tmp_path,
        capture_output=True,
        text=True,
        check=False,
    )
    assert done.returncode == 0, done.stderr
    summary = json.loads(done.stdout)
    assert summary["scenario"] == "obstacle_optimal"
    assert summary["plan"]["status"] == "solve succeeded"
    assert summary["final_shape_error"] < 1e-2
    assert summary["collisions"] == 0
    folder = Path(tmp_path) / "runs" / "obstacle_optimal"
    assert sorted(p.name for p in folder.iterdir()) == [
        ".formation-output.json",
        "laws.png",
        "motion.png",
        "paths.png",
        "plan.npz",
        "shape.png",
        "summary.json",
        "trajectory.npz",
    ]


PLANNED = _edit("v = 1.0\nw = 0.1", "goal = [6.0, 0.0, 0.0]") + "\n[planner]\nintervals = 30\n"


def test_plan_command_writes_the_plan(tmp_path, capsys):
    path = tmp_path / "planned.toml"
    path.write_text(PLANNED)
    out = tmp_path / "plan"
    assert main(["plan", str(path), "--out", str(out), "--json"]) == 0
    summary = json.loads(capsys.readouterr().out)
    assert summary == json.loads((out / "summary.json").read_text())
    assert summary["plan"]["status"] == "solve succeeded"
    assert summary["plan"]["cost"] == pytest.approx(36 / 4, rel=1e-6)
    with np.load(out / "plan.npz", allow_pickle=False) as data:
        assert data["t"].shape == (31,)
        np.testing.assert_allclose(data["state"][-1], [6, 0, 0], atol=1e-9)
        assert data["state_nodes"].shape == (30, 4, 3)


def test_run_with_a_planned_leader(tmp_path, capsys):
    path = tmp_path / "planned.toml"
    path.write_text(PLANNED)
    out = tmp_path / "run"
    assert main(["run", str(path), "--out", str(out), "--json", "--no-plots"]) == 0
    summary = json.loads(capsys.readouterr().out)
    assert summary["plan"]["iterations"] > 0
    assert summary["plan"]["solve_time_s"] > 0
    with np.load(out / "trajectory.npz", allow_pickle=False) as data:
        np.testing.assert_allclose(data["pose"][-1, 0], [6, 0, 0], atol=1e-6)
    assert (out / "plan.npz").exists()


RING = "".join(
    f"\n[[obstacles]]\ncenter = [{6 + 2 * np.cos(a):.4f}, {2 * np.sin(a):.4f}]\nradius = 0.7\n"
    for a in np.linspace(0, 2 * np.pi, 12, endpoint=False)
)


@pytest.mark.parametrize(
    ("text", "words"),
    [
        (
            PLANNED.replace("center = [3.0, 3.0]", "center = [6.0, 0.2]"),
            "the goal (6, 0) lies inside",
        ),
        (PLANNED + RING, "hint: "),
    ],
    ids=["goal in obstacle", "ring of discs"],
)
def test_no_plan_is_exit_3_with_a_hint(tmp_path, capsys, text, words):
    path = tmp_path / "noplan.toml"
    path.write_text(text)
    out = tmp_path / "out"
    assert main(["run", str(path), "--out", str(out)]) == 3
    err = [line for line in capsys.readouterr().err.splitlines() if "no plan" in line]
    assert len(err) == 1 and words in err[0] and "hint: " in err[0]
    assert not out.exists()


def test_safety_and_sensing_keys_are_read():
    scenario = loads_scenario(GOOD)
    assert scenario.safety is not None and scenario.sensing is None
    off = loads_scenario(GOOD + "\n[safety]\nenabled = false\n")
    assert off.safety is None
    sensed = loads_scenario(
        GOOD + "\n[sensing]\nnoise_l = 0.01\ndelay = 2\nestimate_velocity = true\nseed = 5\n"
    )
    assert sensed.sensing is not None
    assert (sensed.sensing.noise_l, sensed.sensing.delay, sensed.sensing.seed) == (0.01, 2, 5)
    assert sensed.sensing.estimate_velocity

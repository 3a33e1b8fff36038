"""Scenario files as the command reads and writes them: what is accepted, the outputs, the
plan command, a planned leader, no plan (exit 3). Bad input is in test_bad_input.py."""

import json
import subprocess
import sys
from pathlib import Path

import numpy as np
import pytest
from fixtures import USER_SCENARIO, edited

from formation.scenarios import builtin_names, load_scenario, loads_scenario
from formation.scenarios.cli import main

GOOD = USER_SCENARIO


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


def test_failed_run_leaves_an_existing_out_untouched(tmp_path, capsys):
    out = tmp_path / "out"
    out.mkdir()
    (out / "keep.txt").write_text("old")
    path = tmp_path / "bad.toml"
    path.write_text(edited("dt = 0.02", "dt = 0.0"))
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


PLANNED = edited("v = 1.0\nw = 0.1", "goal = [6.0, 0.0, 0.0]") + "\n[planner]\nintervals = 30\n"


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


def test_a_scenario_resolves_each_tables_annotations_once_per_process(monkeypatch):
    """Every table of every parse resolved its dataclass's annotations again: a third of a
    parse, paid for each of a sweep's settings."""
    import typing

    from formation.scenarios.spec import fields

    load_scenario("lines_and_arcs")
    resolved: list[type] = []
    real = typing.get_type_hints

    def counted(cls: type) -> dict[str, object]:
        resolved.append(cls)
        return real(cls)

    monkeypatch.setattr(typing, "get_type_hints", counted)
    fields._hints.cache_clear()
    for _ in range(3):
        load_scenario("lines_and_arcs")
    assert resolved and len(resolved) == len(set(resolved)), resolved

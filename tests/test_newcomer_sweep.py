"""What a second newcomer ran into with ``formation sweep``, ``plan`` and ``trajectory.npz``:
errors that did not say how to index, a repeated value merged silently, an inline table
dropping keys silently, a single setting labelled "as set", dots beside their ticks and a tick
outside the axes, lines that read wrong, and a removed robot's pose written as 0."""

from pathlib import Path
from unittest import mock

import matplotlib.figure
import pytest

from formation.planner.receding import Braked
from formation.scenarios.cli import main

pytestmark = pytest.mark.xdist_group("processes")


@pytest.mark.parametrize(
    ("setting", "words"),
    [
        ("followers[7].l=1,2", "followers has 3 items (counted from 0, so [0] to [2])"),
        ("followers.l=1", "followers is an array of tables: write followers[N].l, N from 0"),
        ("robot.d=0.2,0.2", "robot.d: 0.2 is given twice"),
    ],
)
def test_a_bad_set_says_how_to_write_it(tmp_path, capsys, setting, words):
    out = tmp_path / "o"
    assert main(["sweep", "lines_and_arcs", "--set", setting, "--out", str(out)]) == 2
    err = capsys.readouterr().err.strip().splitlines()
    assert len(err) == 1 and words in err[0], err
    assert not out.exists()


def test_an_inline_table_names_the_keys_it_drops(tmp_path, capsys):
    args = ["sweep", "lines_and_arcs", "--set", "robot={d=0.2,radius=0.15}", "--workers", "1"]
    assert main([*args, "--no-plots", "--out", str(tmp_path / "o")]) == 0
    warnings = [line for line in capsys.readouterr().err.splitlines() if "warning" in line]
    assert warnings == [
        "formation: warning: --set robot={...} replaces the whole table, so v_max, w_max, rate, "
        "a_max, alpha_max take their defaults (--set robot.KEY=V sets one)"
    ]


def _sweep_figure(tmp_path: Path, *sets: str) -> matplotlib.figure.Figure:
    """``formation sweep lines_and_arcs`` with ``sets``, one seed: its figure."""
    figures = []
    save = matplotlib.figure.Figure.savefig

    def kept(self, *args, **kwargs):  # type: ignore[no-untyped-def]
        figures.append(self)
        return save(self, *args, **kwargs)

    args = ["sweep", "lines_and_arcs", *(f"--set={s}" for s in sets), "--workers", "1"]
    with mock.patch.object(matplotlib.figure.Figure, "savefig", kept):
        assert main([*args, "--out", str(tmp_path / "o")]) == 0
    (figure,) = figures
    return figure


def test_a_single_setting_is_labelled_by_its_value(tmp_path, capsys):
    figure = _sweep_figure(tmp_path, "robot.d=0.05")
    captured = capsys.readouterr()
    assert "as set" not in captured.out
    assert captured.out.splitlines()[1].startswith("robot.d=0.05 ")
    assert "min robot-robot" in captured.out.splitlines()[0]
    assert "formation: 1 rollout on local processes" in captured.err.splitlines()
    assert [t.get_text() for t in figure.axes[1].get_xticklabels()] == ["robot.d=0.05"]
    assert figure.axes[0].get_title().startswith("lines_and_arcs: 1 rollout, a dot each")


def test_one_seed_dots_sit_on_their_ticks_inside_the_axes(tmp_path):
    """The one dot of a setting was drawn 0.15 left of its tick, and the last tick sat on the
    axes' right edge, its label cut off at the figure's (test_figure_layout.py checks that no
    text leaves the figure)."""
    figure = _sweep_figure(tmp_path, "robot.d=0.05,0.1,0.2")
    for ax in figure.axes:
        assert [float(dots.get_offsets()[0][0]) for dots in ax.collections] == [0.0, 1.0, 2.0]
        low, high = ax.get_xlim()
        assert all(low < tick < high for tick in ax.get_xticks())


def test_the_re_solve_line_says_which_failed_and_when():
    """ "0 failed, the leader braking after 0" read as a time."""
    from formation.scenarios.jobs.pipeline import _failed

    assert _failed(()) == "none failed"
    braked = (Braked(3.5, "infeasible"), Braked(4.0, "infeasible"))
    assert _failed(braked) == "2 failed (the leader braking along its last plan at 3.5, 4 s)"


def test_plan_without_a_goal_says_to_run_the_scenario(tmp_path, capsys):
    assert main(["plan", "lines_and_arcs", "--out", str(tmp_path / "p")]) == 2
    err = capsys.readouterr().err.strip().splitlines()
    assert len(err) == 1 and "leader.goal" in err[0]
    assert "[leader] goal" in err[0] and "`formation run` simulates it" in err[0]


def test_trajectory_npz_keeps_a_removed_robots_real_pose_as_the_api_does(tmp_path):
    """The file wrote 0 for a removed robot's pose, the Python API its pose (it stays there, a
    disc the others must miss)."""
    from importlib import resources

    import numpy as np

    from formation.scenarios import loads_scenario, run
    from formation.scenarios.report.output import write_run

    text = resources.files("formation.scenarios").joinpath("lines_and_arcs.toml").read_text()
    result = run(loads_scenario(text + '\n[[faults]]\nrobot = "R2"\nat = 5.0\n'))
    write_run(result, tmp_path / "o", None)
    with np.load(tmp_path / "o" / "trajectory.npz") as arrays:
        gone = ~arrays["in_formation"][:, 1]
        assert gone.any() and np.isfinite(arrays["pose"]).all()
        np.testing.assert_array_equal(arrays["pose"], result.trajectory.pose)
        assert np.abs(arrays["pose"][gone, 1, :2]).min() > 0.1  # where it stopped, not 0

"""The centralized plan of all robots, and its comparison with leader plan + feedback."""

import json
import math

import numpy as np
import pytest

from formation.control import Disc
from formation.planner import Mesh
from formation.planner.team import KeepBearing, TeamPlanner, TeamProblem
from formation.scenarios.cli import main
from formation.scenarios.jobs.compare import at_shape, compare, v_formation
from formation.scenarios.report.folders import MANIFEST


def test_unobstructed_team_drives_straight():
    """Side by side, no obstacle, the shape already held: each robot's optimum is its own
    straight line (cost Σ L²/T), and the shape term stays zero."""
    starts = ((0.0, 0.0, 0.0), (0.0, 1.0, 0.0), (0.0, -1.0, 0.0))
    goals = tuple((x + 6.0, y, th) for x, y, th in starts)
    keep = (KeepBearing(0, 1, math.hypot(0.2, 1.0), math.atan2(1.0, 0.2)),)
    problem = TeamProblem(starts, goals, 5.0, keep, d=0.2, robot_radius=0.2, mesh=Mesh(10))
    plan = TeamPlanner(problem).solve()
    assert plan.status == "solve succeeded"
    assert plan.cost == pytest.approx(3 * 36 / 5, rel=1e-7)
    np.testing.assert_allclose(plan.velocity_at(np.linspace(0, 5, 11))[..., 0], 1.2, atol=1e-6)


def test_team_keeps_apart_and_clear():
    """Two robots swapping places past a disc: every pair apart and the disc cleared at every
    node and collocation point."""
    starts = ((0.0, 0.0, 0.0), (0.0, 0.8, 0.0))
    goals = ((6.0, 0.8, 0.0), (6.0, 0.0, 0.0))
    problem = TeamProblem(
        starts,
        goals,
        8.0,
        (),
        d=0.2,
        obstacles=(Disc((3.0, 2.0), 0.5),),
        robot_radius=0.2,
        margin=0.05,
        v_max=2.0,
        w_max=2.0,
        mesh=Mesh(20),
    )
    planner = TeamPlanner(problem)
    plan = planner.solve()
    points = plan.state_nodes[..., :2]  # (R, N, d+1, 2)
    gap = np.linalg.norm(points[0] - points[1], axis=-1)
    assert gap.min() >= 0.45 - 1e-6
    assert (np.linalg.norm(points - [3.0, 2.0], axis=-1) >= 0.75 - 1e-6).all()
    assert planner.build_time_s > 0 and plan.solve_time_s > 0


def test_compare_rows_are_measured_and_checked(monkeypatch):
    import formation.scenarios.jobs.compare as compare_module

    meshes = []
    planner_class = compare_module.Planner

    def recording(problem, **kwargs):
        meshes.append(problem.mesh.intervals)
        return planner_class(problem, **kwargs)

    monkeypatch.setattr(compare_module, "Planner", recording)
    rows = compare([2, 3])
    assert meshes == [30, 30, 30]  # the leader alone on the centralized problem's mesh
    # The feedback's one-off builds are shared by every row, and charged to each alike: the
    # first row alone paid them (0.2 s against 0.5 ms), its ratio with builds a different one.
    assert len({(r.feedback_plan_build_s, r.feedback_engine_build_s) for r in rows}) == 1
    for row, robots in zip(rows, (2, 3), strict=True):
        assert row.robots == robots
        assert row.centralized_status == "solve succeeded"
        assert row.centralized_min_gap_m >= 0 and row.feedback_min_gap_m >= 0
        assert row.feedback_final_shape_error < 1e-2
        assert row.ratio == pytest.approx(row.centralized_s / row.feedback_s)
        both = (row.centralized_s + row.centralized_build_s) / (
            row.feedback_s + row.feedback_build_s
        )
        assert row.ratio_with_builds == pytest.approx(both)
        assert row.feedback_build_s == row.feedback_plan_build_s + row.feedback_engine_build_s
        assert row.intervals == 30 and row.centralized_final_shape_error >= 0
        assert row.feedback_s == pytest.approx(row.feedback_plan_s + row.feedback_rollout_s)


def test_v_formation_starts_at_its_shape():
    formation = v_formation(5)
    start = at_shape(formation)
    assert [f.law.leaders for f in formation.followers] == [("R0",)] * 4
    castor = start[3, :2] + formation.d * np.array([1.0, 0.0])
    np.testing.assert_allclose(castor, [2 * math.cos(2.5), 2 * math.sin(2.5)], atol=1e-12)


def test_compare_command(tmp_path, capsys, monkeypatch):
    """Without ``--out`` the results go to runs/compare, as ``formation run``'s go to
    runs/NAME, by the same rules: a folder formation did not write is refused, untouched."""
    monkeypatch.chdir(tmp_path)
    (tmp_path / "runs" / "compare").mkdir(parents=True)
    (tmp_path / "runs" / "compare" / "notes.txt").write_text("mine")
    assert main(["compare", "--robots", "2"]) == 2  # a folder formation did not write
    assert "runs/compare" in capsys.readouterr().err
    assert (tmp_path / "runs" / "compare" / "notes.txt").read_text() == "mine"
    (tmp_path / "runs" / "compare" / "notes.txt").unlink()
    assert main(["compare", "--robots", "2", "--json"]) == 0
    out = tmp_path / "runs" / "compare"
    data = json.loads(capsys.readouterr().out)
    assert data == json.loads((out / "compare.json").read_text())
    assert json.loads((out / MANIFEST).read_text())["command"] == "compare"
    (row,) = data["rows"]
    for key in (
        "robots",
        "centralized_s",
        "centralized_build_s",
        "centralized_status",
        "feedback_s",
        "ratio",
    ):
        assert key in row
    assert (out / "compare.png").stat().st_size > 10_000


def test_compare_rejects_bad_sizes(capsys):
    with pytest.raises(SystemExit) as caught:
        main(["compare", "--robots", "1,x"])
    assert caught.value.code == 2

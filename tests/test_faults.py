"""Faults: a follower removed mid-run (its followers re-attach up the graph, the removed robot
an obstacle), and the lead robot stopping."""

import math
from importlib import resources

import numpy as np
import pytest

from formation.control import Follower, Formation, LPsiLaw, SegmentMotion
from formation.control.analysis.collision import check_collisions
from formation.control.analysis.shape import lpsi_shape_np
from formation.control.engine.settings import LoopSettings
from formation.control.events.faults import Fault, reattach, simulate_with_faults
from formation.control.laws.barrier import SafetyFilter
from formation.control.laws.safety import Safety
from formation.control.laws.switching import Switching
from formation.control.model.graph import FormationError
from formation.control.model.modes import Mode
from formation.scenarios import loads_scenario
from formation.scenarios.cli import main
from formation.scenarios.jobs.pipeline import run

# A column: A behind L, B behind A, C beside B.
COLUMN = Formation(
    "L",
    (
        Follower("A", LPsiLaw("L", 1.0, math.pi)),
        Follower("B", LPsiLaw("A", 1.0, math.pi)),
        Follower("C", LPsiLaw("B", 0.9, -math.pi / 2)),
    ),
    0.2,
)
COLUMN_START = np.array([[0, 0, 0], [-1.2, 0, 0], [-2.4, 0, 0], [-2.4 - 0.2, -0.9, 0]], float)


def test_reattach_keeps_each_place_on_the_removed_robots_leader():
    kept, events = reattach(COLUMN, "A", COLUMN_START, 300, 0.01)
    assert kept.names == ("L", "B", "C")
    law = kept.followers[0].law
    assert isinstance(law, LPsiLaw) and law.leader == "L"
    assert law.l == pytest.approx(2.2) and abs(abs(law.psi) - math.pi) < 1e-12
    assert [(e.robot, e.old_leaders, e.leaders) for e in events] == [("B", ("A",), ("L",))]
    assert kept.followers[1] == COLUMN.followers[2]  # C's leader B is still there


def _column_run(switching: Switching | None, safety: Safety | None = None):
    motion = SegmentMotion.constant(0.5, 0.0, 12.0)
    return simulate_with_faults(
        COLUMN,
        motion,
        COLUMN_START,
        0.01,
        1200,
        (Fault("A", 2.0, "remove"),),
        radius=0.15,
        # Switching alone: the safety filter (off) would keep B off A itself.
        settings=LoopSettings(
            switching=switching, safety=safety, barrier=SafetyFilter(enabled=False)
        ),
    )


def test_a_removed_robot_stands_still_and_the_others_steer_round_it():
    # B, re-attached to L at its place straight behind A, must pass where A stopped.
    blind = _column_run(None)
    assert check_collisions(blind.trajectory, 0.15).contacts  # without switching it runs into A
    # Head-on, l-l on (L, A's disc) starts exactly at its singularity: unguarded, B spins, and
    # the rollout is stopped there as diverged.
    unguarded = _column_run(Switching(0.3, 0.2)).trajectory
    assert unguarded.diverged is not None and unguarded.diverged.robot == "B"
    assert "ω" in unguarded.diverged.reason or "finite" in unguarded.diverged.reason
    assert len(unguarded.t) == unguarded.diverged.step and unguarded.t[-1] < 12.0

    faulted = _column_run(Switching(0.3, 0.2), Safety())
    trajectory = faulted.trajectory
    a = trajectory.names.index("A")
    assert np.ptp(trajectory.pose[200:, a], axis=0).max() == 0.0
    assert np.all(trajectory.mode[200:, a] == Mode.REMOVED)
    assert np.all(trajectory.control[200:, a] == 0.0)
    b = trajectory.names.index("B")
    assert np.any(trajectory.mode[200:, b] == Mode.L_OBSTACLE)
    assert np.abs(trajectory.pose[:, b, 2]).max() < math.pi
    report = check_collisions(trajectory, 0.15)
    assert not report.contacts and report.clearance.between_samples > 0
    last = faulted.phases[-1]
    assert last.formation.names == ("L", "B", "C")
    l, _ = lpsi_shape_np(trajectory.pose[-1, b], trajectory.pose[-1, 0], COLUMN.d)
    assert float(l) == pytest.approx(2.2, abs=1e-2)


def test_the_lead_robot_cannot_be_removed():
    with pytest.raises(FormationError, match="cannot be removed"):
        simulate_with_faults(
            COLUMN, SegmentMotion.constant(0.5, 0, 1), COLUMN_START, 0.1, 10,
            (Fault("L", 0.5, "remove"),), radius=0.15,
        )  # fmt: skip


def _obstacle_line(extra: str) -> str:
    text = resources.files("formation.scenarios").joinpath("obstacle_line.toml").read_text()
    return text + extra


def test_a_removal_in_a_scenario_is_recorded_as_switches():
    scenario = loads_scenario(_obstacle_line('\n[[faults]]\nrobot = "R2"\nat = 6.0\n'))
    summary = run(scenario).summary
    moved = {(s.robot, s.from_, s.leaders and s.leaders[0]) for s in summary.switches if s.t == 6.0}
    assert moved == {
        ("R3", "l-l", "R1"),
        ("R4", "l-psi", "R1"),
        ("R5", "l-l", "R3"),
        ("R2", "l-psi", None),
    }
    assert {s.to for s in summary.switches if s.robot == "R2"} == {"removed"}
    assert summary.collisions == 0
    assert summary.final_shape_error < 1e-2


def test_a_stopping_leader_makes_its_followers_hold():
    text = _obstacle_line('\n[[faults]]\nrobot = "R1"\nat = 4.0\nkind = "stop"\n')
    scenario = loads_scenario(text)
    assert scenario.safety == Safety()
    result = run(scenario)
    # It brakes from the stop on as its drivers allow (a_max), then stands still.
    v = result.trajectory.control[400:, 0, 0]
    a_max, tick = scenario.robot.a_max, scenario.ticks * scenario.dt
    braking = int(np.ceil(v[0] / (a_max * tick))) * scenario.ticks
    assert np.all(v[braking:] == 0.0) and np.all(v[: braking - scenario.ticks] > 0.0)
    assert np.all(np.diff(v) <= 0.0) and np.all(np.diff(v) >= -a_max * tick * (1 + 1e-12))
    held = {s.robot for s in result.summary.switches if s.to == "hold"}
    assert held == {"R2", "R3", "R4", "R5", "R6"}
    assert result.summary.collisions == 0


@pytest.mark.parametrize(
    ("extra", "key", "words"),
    [
        ('robot = "R1"\nat = 1.0\n', "faults[0].robot", "lead robot cannot be removed"),
        ('robot = "R2"\nat = 1.0\nkind = "stop"\n', "faults[0].kind", "only the lead robot"),
        ('robot = "R9"\nat = 1.0\n', "faults[0].robot", "no robot named"),
        ('robot = "R2"\nat = 99.0\n', "faults[0].at", "must lie in"),
        ('robot = "R2"\nat = 1.0\nkind = "explode"\n', "faults[0].kind", "remove or stop"),
        (
            'robot = "R2"\nat = 1.0\n\n[[faults]]\nrobot = "R2"\nat = 2.0\n',
            "faults[1].robot",
            "twice",
        ),
    ],
)
def test_bad_faults_exit_2(tmp_path, capsys, extra, key, words):
    path = tmp_path / "bad.toml"
    path.write_text(_obstacle_line("\n[[faults]]\n" + extra))
    assert main(["run", str(path), "--out", str(tmp_path / "o"), "--no-plots"]) == 2
    err = capsys.readouterr().err.strip().splitlines()
    assert len(err) == 1 and f": {key}: " in err[0] and words in err[0], err


def test_removal_keeps_the_far_robot_out_of_obstacle_reports():
    scenario = loads_scenario(_obstacle_line('\n[[faults]]\nrobot = "R4"\nat = 3.0\n'))
    result = run(scenario)
    assert result.trajectory.obstacle.max() < len(scenario.obstacles)


def test_every_follower_removed_leaves_the_lead_robot_driving_alone():
    """Both followers removed at once (an exit 1 before: no shapes to stack for none)."""
    text = _obstacle_line("")
    for name in ("R2", "R3", "R4", "R5", "R6"):
        text += f'\n[[faults]]\nrobot = "{name}"\nat = 1.0\n'
    result = run(loads_scenario(text))
    removed = result.trajectory.mode[-1, 1:]
    assert (removed == Mode.REMOVED).all()
    assert result.trajectory.control[-1, 0, 0] > 0  # the lead robot drives on
    assert result.summary.collisions == 0


def test_a_removed_robot_is_masked_in_the_trajectory_file_not_nan(tmp_path):
    """Its shape error was NaN after the removal; now a documented mask, and no NaN at all."""
    from formation.scenarios.report.output import write_run

    scenario = loads_scenario(_obstacle_line('\n[[faults]]\nrobot = "R2"\nat = 6.0\n'))
    result = run(scenario)
    write_run(result, tmp_path / "o", None)
    with np.load(tmp_path / "o" / "trajectory.npz") as arrays:
        for name in arrays.files:
            if arrays[name].dtype.kind == "f":
                assert np.isfinite(arrays[name]).all(), name
        present, t = arrays["in_formation"], arrays["t"]
        r2 = list(arrays["names"]).index("R2")
        assert present[t < 6.0 - 1e-9, r2].all() and not present[t > 6.0 + 0.1, r2].any()
        assert present[:, 0].all()

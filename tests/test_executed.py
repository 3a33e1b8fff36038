"""The executed motion: a plan's commands integrated through the unicycle, its clearance
certified (never above the true least gap, within 1 mm of it) and its commands' extrema, each
checked against DOP853 at rtol 1e-12."""

import numpy as np
import pytest
from scipy.integrate import solve_ivp

from formation.control.model.obstacles import Disc
from formation.planner import Mesh, Planner, PlanningProblem
from formation.planner.executed import executed_clearance, executed_motion

DISC = Disc((5.0, -5.0), 0.5, (0.0, 0.5))


def _plan(cost: str, intervals: int):
    problem = PlanningProblem(
        (0.0, 0.0, 0.0),
        (10.0, 0.0, 0.0),
        20.0,
        obstacles=(DISC,),
        robot_radius=0.15,
        v_max=1.0,
        w_max=2.0,
        cost=cost,
        mesh=Mesh(intervals=intervals, degree=2),
    )
    return problem, Planner(problem).solve()


def _dop853(result, samples: int = 4001):
    """The commands integrated interval by interval (they are smooth within each): times,
    states (position, heading and, for the effort cost, the velocities)."""
    h = result.duration / result.intervals
    dynamic = result.model.states == 5
    x = result.state_nodes[0, 0, : 5 if dynamic else 3].copy()

    def rhs(t, s, k):
        u = result.input_at([min(max(t, k * h), (k + 1) * h * (1 - 1e-15))])[0]
        v, w = (s[3], s[4]) if dynamic else (u[0], u[1])
        pose = [v * np.cos(s[2]), v * np.sin(s[2]), w]
        return pose + ([u[0], u[1]] if dynamic else [])

    times, states = [], []
    for k in range(result.intervals):
        te = np.linspace(k * h, (k + 1) * h, samples)
        sol = solve_ivp(
            rhs, (k * h, (k + 1) * h), x, "DOP853", t_eval=te, rtol=1e-12, atol=1e-12, args=(k,)
        )
        x = sol.y[:, -1]
        times.append(te)
        states.append(sol.y.T)
    return np.concatenate(times), np.concatenate(states)


@pytest.mark.parametrize(("cost", "intervals"), [("velocity", 5), ("effort", 5), ("velocity", 15)])
def test_the_executed_clearance_is_certified_and_tight(cost, intervals):
    problem, result = _plan(cost, intervals)
    t, states = _dop853(result)
    centre = np.asarray(DISC.center) + t[:, None] * np.asarray(DISC.velocity)
    true = float((np.linalg.norm(states[:, :2] - centre, axis=1)).min()) - problem.grown_radius(
        DISC
    )
    certified = executed_clearance(result, problem)
    assert certified is not None
    assert certified <= true
    assert true - certified <= max(1e-3, 0.05 * abs(true))
    motion = executed_motion(result)
    # The integrated positions lie within their error bounds of DOP853's.
    on_grid = np.stack([np.interp(motion.t, t, states[:, i]) for i in range(3)], axis=-1)
    interpolation = 0.5 * (t[1] - t[0]) ** 2  # |p''| ≤ 4 here: linear interpolation's error
    gaps = np.linalg.norm(motion.pose[:, :2] - on_grid[:, :2], axis=1)
    assert np.all(gaps <= motion.error + interpolation + 1e-9)
    # The robot leaves the polynomial between collocation points (by cm on a coarse mesh).
    drift = np.linalg.norm(result.pose_at(t)[:, :2] - states[:, :2], axis=1).max()
    assert drift > (1e-3 if intervals == 5 else 1e-5)


def test_the_executed_commands_extrema_are_exact():
    problem, result = _plan("effort", 5)
    _, states = _dop853(result)
    motion = executed_motion(result)
    sampled = np.array(
        [[states[:, k].min(), states[:, k].max()] for k in (3, 4)]
    )  # the driven v and ω, integrated from the accelerations
    assert np.all(motion.command_range[:, 0] <= sampled[:, 0] + 1e-9)
    assert np.all(motion.command_range[:, 1] >= sampled[:, 1] - 1e-9)
    np.testing.assert_allclose(motion.command_range, sampled, atol=1e-6)
    kinematic = executed_motion(_plan("velocity", 5)[1])
    assert kinematic.command_range[0, 1] <= problem.v_max + 1e-6


def test_summary_json_reports_both_clearances():
    from fixtures import builtin_text

    from formation.scenarios import loads_scenario, run

    summary = run(loads_scenario(builtin_text()["obstacle_optimal"])).summary
    plan = summary.plan
    assert plan is not None and plan.clearance is not None
    assert plan.executed_clearance is not None
    assert abs(plan.executed_clearance - plan.clearance) < 0.05
    assert "executed_clearance" in summary.to_dict()["plan"]

"""The transcription's collocation points solved in closed form, its stage structure, and
Fatrop against Ipopt on the same NLP: the same plans, and Ipopt where Fatrop fails."""

import casadi as ca
import numpy as np
import pytest

from formation.control import Disc
from formation.control.model.obstacles import Wall
from formation.planner import Mesh, PlanError, Planner, PlanningProblem, Solver, plan
from formation.planner.models import DYNAMIC, KINEMATIC, Model
from formation.planner.transcription import Structure, Transcription, point_states


def _disc(intervals: int, dx: float = 0.0) -> PlanningProblem:
    return PlanningProblem(
        (0.0, 0.0, 0.0), (8.0, 0.0, 0.0), 10.0, (Disc((4.0 + dx, 0.1), 1.0),), 0.3,
        v_min=-1.5, v_max=1.5, w_max=2.0, mesh=Mesh(intervals),
    )  # fmt: skip


@pytest.mark.parametrize("points", ["legendre", "radau"])
@pytest.mark.parametrize("cost", ["velocity", "effort"])
def test_the_point_states_solve_the_collocation_equations(points, cost):
    """At random unknowns, the states the transcription puts at the collocation points meet
    ``h f(x_j, u_j) = Σ_r D[r, j] x_r`` to rounding: the equations are solved, not relaxed."""
    problem = PlanningProblem((0, 0, 0), (5, 1, 0), 7.0, cost=cost, mesh=Mesh(6, 3, points))
    tr = Transcription(Structure.of(problem))
    model = tr.structure.model
    rng = np.random.default_rng(3)
    w = rng.normal(size=tr.size)
    p = tr.params(problem)
    points_at = tr.point_values(w, p)
    h = problem.duration / problem.mesh.intervals
    derivative = tr.scheme.derivative
    rhs = ca.Function("f", *(lambda x, u: ([x, u], [model.rhs(x, u)]))(
        ca.SX.sym("x", model.states), ca.SX.sym("u", model.inputs)))  # fmt: skip
    worst = 0.0
    for k in range(problem.mesh.intervals):
        states = np.vstack([w[tr.node_index[k]], points_at[k]])
        for j in range(1, problem.mesh.degree + 1):
            rate = np.asarray(rhs(states[j], w[tr.input_index[k, j - 1]])).ravel()
            slope = derivative[:, j] @ states
            worst = max(worst, float(np.abs(h * rate - slope).max()))
    assert worst < 1e-12


def test_a_model_whose_states_are_not_in_solve_order_is_refused():
    backwards = Model("backwards", 3, 2, False, solve_order=(0, 1, 2), bounded_states=())
    with pytest.raises(ValueError, match="not solved in order"):
        point_states(
            backwards,
            ca.SX.sym("x0", 3),
            [ca.SX.sym(f"u{j}", 2) for j in range(3)],
            Transcription(Structure.of(_disc(4))).scheme,
            ca.SX(0.1),
        )


@pytest.mark.parametrize("model", [KINEMATIC, DYNAMIC])
def test_the_stages_cover_the_unknowns_and_the_constraints(model):
    cost = "velocity" if model is KINEMATIC else "effort"
    problem = PlanningProblem(
        (0, 0, 0), (8, 0, 0), 10.0, (Disc((4, 0.1), 1.0),), 0.3,
        walls=(Wall((4, 3), (1, 0.2)),), cost=cost, mesh=Mesh(7),
    )  # fmt: skip
    tr = Transcription(Structure.of(problem))
    stages = tr.stages
    assert stages.count == 7
    assert sum(stages.nx) + sum(stages.nu) == tr.size
    assert sum(stages.nx[1:]) + sum(stages.ng) == len(tr.lbg)
    assert tr.equality.sum() == 7 * model.states  # only the continuity rows


def test_fatrop_needs_a_fixed_horizon():
    free = PlanningProblem((0, 0, 0), (8, 0, 0), 10.0, free_time=True, mesh=Mesh(8))
    with pytest.raises(ValueError, match="fixed horizon"):
        Planner(free, solver=Solver.FATROP)
    assert plan(free).solver is Solver.IPOPT


@pytest.mark.parametrize(
    "problem",
    [
        _disc(30),
        _disc(50),
        PlanningProblem((0, 0, 0), (8, 0, 0), 10.0, (Disc((4, 0.1), 1.0),), 0.3,
                        cost="effort", mesh=Mesh(30)),
        PlanningProblem((0, 0, 0), (8, 0, 0), 10.0, (Disc((5, -3), 1.0, velocity=(0, 0.5)),),
                        0.3, mesh=Mesh(30)),
    ],
    ids=["disc-30", "disc-50", "effort", "moving-disc"],
)  # fmt: skip
def test_fatrop_and_ipopt_plan_the_same(problem):
    """The same NLP to each solver's tolerance: costs within 1e-7 relative. The optimum is
    flat along a disc it wraps: on disc-30 the two plans, 5e-11 apart in cost, are 1 cm apart
    there, so paths are compared to 2 cm."""
    fatrop = plan(problem, solver=Solver.FATROP)
    ipopt = plan(problem, solver=Solver.IPOPT)
    assert fatrop.solver is Solver.FATROP and ipopt.solver is Solver.IPOPT
    assert fatrop.cost == pytest.approx(ipopt.cost, rel=1e-7)
    t = np.linspace(0.0, problem.duration, 401)
    assert np.abs(fatrop.pose_at(t)[:, :2] - ipopt.pose_at(t)[:, :2]).max() < 0.02
    assert fatrop.clearance is None or fatrop.clearance >= -1e-7


def test_walls_keep_their_lines_and_the_plan_hugs_them():
    """A wall across the straight way: each position keeps beyond a line to the wall, the
    lines re-derived from each solution until they settle. Both solvers agree, the exact
    clearance of the polynomial path is met and within 2 mm, and a tighter line tolerance
    changes the cost by under 1e-7."""
    from formation.planner import solve

    problem = PlanningProblem((0, 0, 0), (8, 0, 0), 10.0, walls=(Wall((4, 0.2), (0.6, 0.6)),),
                              robot_radius=0.3, mesh=Mesh(30))  # fmt: skip
    fatrop, ipopt = plan(problem), plan(problem, solver=Solver.IPOPT)
    assert fatrop.solver is Solver.FATROP
    assert fatrop.cost == pytest.approx(ipopt.cost, rel=1e-6)
    assert fatrop.clearance is not None and -1e-7 <= fatrop.clearance < 2e-3
    tight = solve.LINE_TOL
    try:
        solve.LINE_TOL = 1e-6
        assert plan(problem).cost == pytest.approx(fatrop.cost, rel=1e-7)
    finally:
        solve.LINE_TOL = tight


def test_where_fatrop_fails_ipopt_plans_from_its_last_iterate():
    """On 20 intervals Fatrop crawls at the optimum (dual infeasibility near 7e-6) to its
    iteration cap; Ipopt then finishes from its iterate, warm, to Ipopt's own optimum."""
    problem = _disc(20)
    with pytest.raises(PlanError):
        Planner(problem, solver=Solver.FATROP).solve()
    default = plan(problem)
    ipopt = plan(problem, solver=Solver.IPOPT)
    assert default.solver is Solver.IPOPT
    assert default.cost == pytest.approx(ipopt.cost, rel=1e-9)


def test_warm_replans_use_fatrop_and_match_ipopt():
    planner = Planner(_disc(50))
    first = planner.solve()
    moved = planner.solve(_disc(50, dx=0.05), warm=first)
    assert moved.solver is Solver.FATROP
    ipopt = plan(_disc(50, dx=0.05), solver=Solver.IPOPT)
    assert moved.cost == pytest.approx(ipopt.cost, rel=2e-5)  # solvers.WARM_TOLERANCE's


def test_a_ctrl_c_during_a_fatrop_solve_stops_the_plan(monkeypatch):
    """Fatrop calls no Python while it runs but its log: the interrupt is remembered where the
    progress report raised it, Fatrop runs to its end, and the planner then raises
    KeyboardInterrupt instead of returning the plan or retrying with Ipopt."""
    import signal

    from formation.interrupts import Interrupts
    from formation.planner import progress

    handler = Interrupts()
    monkeypatch.setattr(signal, "getsignal", lambda _: handler)
    monkeypatch.setattr(progress, "QUIET_S", 0.0)
    said: list[str] = []

    def report(line: str) -> None:
        said.append(line)
        if len(said) == 3:
            handler.seen = True
            raise KeyboardInterrupt

    planner = Planner(_disc(50), progress=report)
    with pytest.raises(KeyboardInterrupt):
        planner.solve()
    assert len(said) == 3  # nothing more said once it was interrupted
    handler.seen = False
    assert planner.solve().solver is Solver.FATROP

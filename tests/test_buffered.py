"""The planner's solvers called through CasADi's FunctionBuffer (planner/buffered.py): the same
outputs as the Function's own call, bit for bit, each input not given at its default."""

import casadi as ca
import numpy as np
import pytest

from formation.control.model.obstacles import Disc
from formation.planner import Mesh, Planner, PlanningProblem
from formation.planner.buffered import Buffered
from formation.planner.solvers import Solver


def _problem() -> PlanningProblem:
    return PlanningProblem(
        start=(0.0, 0.0, 0.0),
        goal=(8.0, 0.0, 0.0),
        duration=10.0,
        obstacles=(Disc((4.0, 0.1), 1.0),),
        robot_radius=0.3,
        v_max=1.5,
        w_max=2.0,
        mesh=Mesh(intervals=50),
    )


@pytest.mark.parametrize("which", [Solver.FATROP, Solver.IPOPT])
def test_a_buffered_solve_gives_the_functions_own_outputs_bit_for_bit(which):
    problem = _problem()
    planner = Planner(problem, solver=which)
    tr = planner.transcription
    lbx, ubx = tr.bounds(problem)
    lbg, ubg = tr.constraint_bounds(problem)
    arguments = dict(x0=planner._guess(problem)[0], lbx=lbx, ubx=ubx, lbg=lbg, ubg=ubg)
    arguments["p"] = tr.params(problem)
    solver = planner._solver(which, warm=False).solver
    direct = solver(**arguments)
    out, stats = Buffered(solver)(**arguments)  # lam_x0, lam_g0 at their defaults
    assert stats["success"] and stats["iter_count"] == solver.stats()["iter_count"]
    for name in solver.name_out():
        assert np.array_equal(out[name], np.asarray(direct[name]).ravel()), name


def test_a_buffered_call_refuses_an_input_the_function_has_not():
    x = ca.SX.sym("x")
    with pytest.raises(KeyError, match="x1"):
        Buffered(ca.Function("f", [x], [2 * x], ["x0"], ["y"]))(x1=1.0)

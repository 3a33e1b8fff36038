"""The planner against its strongest peers on the same problem, as CPU-time ratios in one run,
and the built-in scenes' solves against their targets.

The 8 m disc-avoidance problem: start (0, 0, 0), goal (8, 0, 0), T = 10 s, a disc at (4, 0.1) of
radius 1.0, robot radius 0.3, |v| ≤ 1.5, |ω| ≤ 2, minimum ∫ v² + ω² dt, 50 intervals. ``cold``:
a fresh solve from each side's own guess; ``warm``: a re-solve from the previous solution and
its multipliers after the disc moved 5 cm. The peers, each with Ipopt's default tolerance
(cold) or the planner's own re-solve tolerance (warm: ``WARM_TOLERANCE``, as the planner's warm
re-solve stops at):

- rockit's ``DirectCollocation`` (Legendre, degree 3) and ``MultipleShooting`` (RK4) with
  ``expand=True``, as rockit's docs advise for speed (``pip install 'formation[bench]'``;
  skipped when rockit is not installed); their costs are checked to agree;
- the textbook CasADi Opti collocation (``expand=True``), cold from a straight-line guess and
  warm from the previous solution and its multipliers with Ipopt's warm-start options
  (``warm_start_init_point`` and small bound pushes, a small initial barrier parameter).

Every side is built and solved once before it is timed; the variants are timed in turn within
each repetition (interleaved, so load hits them alike), by ``time.process_time``, medians
reported. ``--scenes`` also times ``crossing_turn``'s re-solves and ``corridor_bend``'s plan.
Prints JSON with ``--json``."""

import argparse
import functools
import json
import statistics
import sys
import time
from collections.abc import Callable
from dataclasses import dataclass
from pathlib import Path
from typing import Any

# Run as a script, this file's folder comes first on sys.path and its name hides the package.
sys.path[:] = [p for p in sys.path if Path(p or ".").resolve() != Path(__file__).parent.resolve()]

import casadi as ca  # noqa: E402
import numpy as np  # noqa: E402
from numpy.typing import NDArray  # noqa: E402

from formation.control import Disc  # noqa: E402
from formation.planner import Mesh, Planner, PlanningProblem, PlanResult  # noqa: E402
from formation.planner.collocation import Collocation  # noqa: E402
from formation.planner.ipopt import ipopt_options  # noqa: E402
from formation.planner.solvers import WARM_TOLERANCE, Solver  # noqa: E402
from formation.scenarios.jobs.pipeline import plan_leader  # noqa: E402
from formation.scenarios.spec.load import load_scenario  # noqa: E402

TARGETS = {
    "cold_over_rockit": 0.4,
    "cold_over_rockit_shooting": 0.6,
    "warm_over_textbook_warm": 0.25,
    "crossing_turn_replan_median_s": 0.003,
    "corridor_bend_s": 5.0,
}
"""Issue 36's targets: ratios (and crossing_turn's median re-solve, s) at most these;
corridor_bend's plan at most 5 s (issue 22's)."""
MOVE = 0.05
"""m: how far the disc moves between a plan and its warm re-solve."""
VM = "fatrop_vm"
"""The planner with Fatrop on CasADi's functions of the whole NLP in its virtual machine, not
the compiled ones (the same iterates)."""


def problem(intervals: int, dx: float = 0.0) -> PlanningProblem:
    return PlanningProblem(
        start=(0.0, 0.0, 0.0),
        goal=(8.0, 0.0, 0.0),
        duration=10.0,
        obstacles=(Disc((4.0 + dx, 0.1), 1.0),),
        robot_radius=0.3,
        v_min=-1.5,
        v_max=1.5,
        w_max=2.0,
        mesh=Mesh(intervals=intervals),
    )


def cpu(run: Callable[[], Any]) -> tuple[float, Any]:
    """(CPU seconds, value) of ``run()``."""
    clock = time.process_time()
    value = run()
    return time.process_time() - clock, value


@dataclass(frozen=True)
class Solved:
    """A textbook solution: its unknowns, multipliers, cost and iterations."""

    x: NDArray[np.float64]
    lam_g: NDArray[np.float64]
    cost: float
    iterations: int


class Textbook:
    """The usual Opti direct collocation of :func:`problem` (the disc's centre a parameter),
    Ipopt cold or, with ``warm``, with its warm-start options."""

    def __init__(self, intervals: int, *, warm: bool) -> None:
        c = Collocation.of(3, "legendre")
        opti = ca.Opti()
        h = 10.0 / intervals
        self.centre = opti.parameter(2)
        x = opti.variable(3, intervals + 1)
        cost = 0
        opti.subject_to(x[:, 0] == [0, 0, 0])
        opti.subject_to(x[:, -1] == [8, 0, 0])
        for k in range(intervals):
            xc = opti.variable(3, 3)
            uc = opti.variable(2, 3)
            pts = [x[:, k]] + [xc[:, j] for j in range(3)]
            for j in range(1, 4):
                xp = sum(c.derivative[r, j] * pts[r] for r in range(4))
                th = pts[j][2]
                u = uc[:, j - 1]
                opti.subject_to(h * ca.vertcat(u[0] * ca.cos(th), u[0] * ca.sin(th), u[1]) == xp)
                cost += c.weights[j] * h * ca.sumsqr(u)
                opti.subject_to(ca.sumsqr(pts[j][:2] - self.centre) >= 1.3**2)
                opti.subject_to(opti.bounded(-1.5, u[0], 1.5))
                opti.subject_to(opti.bounded(-2, u[1], 2))
                opti.set_initial(xc[0, j - 1], 8 * (k + c.tau[j]) / intervals)
            opti.subject_to(sum(c.end[r] * pts[r] for r in range(4)) == x[:, k + 1])
        opti.set_initial(x[0, :], np.linspace(0, 8, intervals + 1))
        opti.minimize(cost)
        options = ipopt_options(warm=warm)
        if warm:  # the tolerance the planner's own warm re-solve stops at
            options["ipopt"]["tol"] = WARM_TOLERANCE
        opti.solver("ipopt", {"print_time": False, "expand": True}, options["ipopt"])
        self.opti, self.cost = opti, cost
        self.guess = opti.debug.value(opti.x, opti.initial())

    def solve(self, dx: float = 0.0, start: Solved | None = None) -> Solved:
        """The solution with the disc moved ``dx``, from ``start`` (a solution of a textbook
        of the same size) with its multipliers, else from the straight-line guess."""
        opti = self.opti
        opti.set_value(self.centre, [4.0 + dx, 0.1])
        if start is None:
            opti.set_initial(opti.x, self.guess)
            opti.set_initial(opti.lam_g, np.zeros(opti.ng))
        else:
            opti.set_initial(opti.x, start.x)
            opti.set_initial(opti.lam_g, start.lam_g)
        solution = opti.solve()
        return Solved(
            np.asarray(solution.value(opti.x)),
            np.asarray(solution.value(opti.lam_g)),
            float(solution.value(self.cost)),
            int(solution.stats()["iter_count"]),
        )


def rockit_ocp(
    base: PlanningProblem,
    horizon: float,
    pose: tuple[float, float, float],
    apex: float,
    *,
    shooting: bool = False,
    expand: bool = True,
) -> Any | None:
    """rockit's DirectCollocation (Legendre, degree 3) or with ``shooting`` its
    MultipleShooting (RK4), on ``base.mesh``'s intervals, of ``base``: its bounds, its one disc
    grown, its goal, over ``horizon`` s from ``pose`` (a parameter set to it), guessed along
    the straight way bent to ``y = apex`` halfway; Ipopt with ``expand``; None without
    rockit."""
    try:
        from rockit import (  # type: ignore[import-not-found,import-untyped,unused-ignore]
            DirectCollocation,
            MultipleShooting,
            Ocp,
        )
    except ImportError:
        return None
    ocp = Ocp(T=horizon)
    x, y, th = ocp.state(), ocp.state(), ocp.state()
    v, w = ocp.control(), ocp.control()
    ocp.set_der(x, v * ca.cos(th))
    ocp.set_der(y, v * ca.sin(th))
    ocp.set_der(th, w)
    ocp.add_objective(ocp.integral(v**2 + w**2))
    assert base.v_max is not None and base.w_max is not None
    ocp.subject_to(base.v_min <= (v <= base.v_max))
    ocp.subject_to(-base.w_max <= (w <= base.w_max))
    start = ocp.parameter(3)
    ocp.subject_to(ocp.at_t0(ca.vertcat(x, y, th)) == start)
    ocp.subject_to(ocp.at_tf(ca.vertcat(x, y, th)) == ca.vertcat(*base.goal))
    disc = base.obstacles[0]
    grown = base.grown_radius(disc)
    ocp.subject_to((x - disc.center[0]) ** 2 + (y - disc.center[1]) ** 2 >= grown**2)
    ocp.set_initial(x, pose[0] + (base.goal[0] - pose[0]) * ocp.t / ocp.T)
    ocp.set_initial(y, pose[1] + (apex - pose[1]) * ca.sin(ca.pi * ocp.t / ocp.T))
    options = {"ipopt.print_level": 0, "print_time": False, "ipopt.sb": "yes", "expand": expand}
    ocp.solver("ipopt", options)
    intervals = base.mesh.intervals
    method = (
        MultipleShooting(N=intervals, M=1, intg="rk")
        if shooting
        else DirectCollocation(N=intervals, degree=3, scheme="legendre")
    )
    ocp.method(method)
    ocp.set_value(start, list(pose))
    return ocp


def _rockit(intervals: int, shooting: bool) -> Callable[[], tuple[float, int]] | None:
    """A cold solve of rockit's OCP of the problem, built and solved once: ``() -> (cost,
    iterations)``; None without rockit."""
    base = problem(intervals)
    ocp = rockit_ocp(base, base.duration, base.start, apex=-1.5, shooting=shooting)
    if ocp is None:
        return None
    ocp.solve()

    def solve() -> tuple[float, int]:
        solution = ocp.solve()
        return float(solution.value(ocp.objective)), int(solution.stats["iter_count"])

    return solve


def _median(times: list[float]) -> float:
    return statistics.median(times)


def measure(intervals: int, repeat: int) -> dict[str, Any]:
    """Every variant, built and solved once, then timed ``repeat`` times in turn."""
    planners = {which.value: Planner(problem(intervals), solver=which) for which in Solver}
    planners[VM] = Planner(problem(intervals), solver=Solver.FATROP, compiled=False)
    moved = problem(intervals, dx=MOVE)
    for p in planners.values():  # the cold and the warm solvers built, not timed
        p.solve(moved, warm=p.solve())
    cold_book, warm_book = Textbook(intervals, warm=False), Textbook(intervals, warm=True)
    warm_book.solve(MOVE, cold_book.solve())
    made = {"rockit": _rockit(intervals, False), "rockit_shooting": _rockit(intervals, True)}
    rockits = {name: solve for name, solve in made.items() if solve is not None}
    times: dict[str, list[float]] = {}
    facts: dict[str, dict[str, float]] = {}

    def timed(name: str, run: Callable[[], Any]) -> Any:
        seconds, value = cpu(run)
        times.setdefault(name, []).append(seconds)
        return value

    for _ in range(repeat):
        first: Solved = timed("textbook", cold_book.solve)
        again: Solved = timed("textbook_warm", functools.partial(warm_book.solve, MOVE, first))
        for name, solved in (("textbook", first), ("textbook_warm", again)):
            facts[name] = {"cost": solved.cost, "iterations": solved.iterations}
        for name, solve in rockits.items():
            cost, count = timed(name, solve)
            facts[name] = {"cost": cost, "iterations": count}
        for name, planner in planners.items():
            cold: PlanResult = timed(name, planner.solve)
            warm: PlanResult = timed(
                f"{name}_warm", functools.partial(planner.solve, moved, warm=cold)
            )
            facts[name] = {"cost": cold.cost, "iterations": cold.iterations}
            facts[f"{name}_warm"] = {"cost": warm.cost, "iterations": warm.iterations}
            assert cold.clearance is not None
            facts[name]["clearance_m"] = cold.clearance
    solves: dict[str, Any] = {
        name: {"cpu_s": _median(t), **facts[name]} for name, t in times.items()
    }
    for name in (Solver.FATROP.value, VM):
        solves[name]["evaluations"] = evaluations(planners[name])
    return solves


def evaluations(planner: Planner) -> dict[str, float]:
    """Where the last cold Fatrop solve of ``planner`` spent its function evaluations (CPU
    seconds by CasADi's count), whether they were compiled (1) or CasADi's of the whole NLP
    in its virtual machine (0), and there the Hessian's size in its instructions."""
    built = planner._solver(Solver.FATROP, warm=False)
    names = ("nlp_hess_l", "nlp_jac_g", "nlp_g", "nlp_grad_f", "nlp_f")
    # A solver called through its buffer adds each call's evaluation times to the last's:
    # one more cold solve's share is the difference.
    before = {name: float(built.call.stats.get(f"t_proc_{name}", 0.0)) for name in names}
    planner.solve()
    stats, solver = built.call.stats, built.solver
    found = {name: float(stats[f"t_proc_{name}"]) - before[name] for name in names}
    hessian = solver.get_function("nlp_hess_l")
    found["compiled"] = float(hessian.class_name() != "SXFunction")
    if not found["compiled"]:
        found["hessian_instructions"] = float(hessian.n_instructions())
    return found


def scenes() -> dict[str, float]:
    """crossing_turn's median re-solve (wall clock, as the receding planner times it) and its
    CPU time a re-solve (the whole plan's, its build and first solve included, over the
    re-solves: an upper bound), and corridor_bend's plan (build and solve, CPU), seconds."""
    turn_cpu, turn = cpu(lambda: plan_leader(load_scenario("crossing_turn")))
    assert turn.receding is not None
    seconds, _ = cpu(lambda: plan_leader(load_scenario("corridor_bend")))
    replans = len(turn.receding.solve_times)
    return {
        "crossing_turn_replan_median_s": statistics.median(turn.receding.solve_times),
        "crossing_turn_cpu_per_replan_s": turn_cpu / replans,
        "crossing_turn_replans": replans,
        "corridor_bend_s": seconds,
    }


def ratios(solves: dict[str, Any]) -> dict[str, float]:
    fatrop = solves[Solver.FATROP.value]["cpu_s"]
    found = {
        "cold_over_textbook": fatrop / solves["textbook"]["cpu_s"],
        "warm_over_textbook_warm": solves["fatrop_warm"]["cpu_s"]
        / solves["textbook_warm"]["cpu_s"],
        "cold_over_vm": fatrop / solves[VM]["cpu_s"],
        "warm_over_vm": solves["fatrop_warm"]["cpu_s"] / solves[f"{VM}_warm"]["cpu_s"],
    }
    for name in ("rockit", "rockit_shooting"):
        if name in solves:
            found[f"cold_over_{name}"] = fatrop / solves[name]["cpu_s"]
    return found


def main() -> None:
    parser = argparse.ArgumentParser(description=__doc__)
    parser.add_argument("--intervals", type=int, default=50)
    parser.add_argument("--repeat", type=int, default=7)
    parser.add_argument("--json", action="store_true")
    parser.add_argument("--scenes", action="store_true", help="also time the built-in scenes")
    parser.add_argument("--out", type=Path, help="also write the JSON here")
    args = parser.parse_args()

    solves = measure(args.intervals, args.repeat)
    result: dict[str, Any] = {
        "intervals": args.intervals,
        "repeat": args.repeat,
        "clock": "process_time",
        "solves": solves,
        **ratios(solves),
    }
    if "rockit_shooting" in solves:
        cost = solves["rockit"]["cost"]
        result["rockit_costs_agree"] = abs(solves["rockit_shooting"]["cost"] - cost) <= 1e-6 * cost
    if args.scenes:
        timed = scenes()
        result["scenes"] = timed
        result |= timed
    result["targets"] = {
        name: {"at_most": limit, "met": bool(result[name] <= limit)}
        for name, limit in TARGETS.items()
        if name in result
    }
    if args.out is not None:
        args.out.write_text(json.dumps(result, indent=2) + "\n")
    if args.json:
        print(json.dumps(result, indent=2))
        return
    for name, row in solves.items():
        print(
            f"{name:16s} {row['cpu_s'] * 1e3:7.1f} ms CPU  {row['iterations']:3d} iterations  "
            f"cost {row['cost']:.7f}"
        )
    for name, target in result["targets"].items():
        print(f"{name:30s} {result[name]:8.3f}  target <= {target['at_most']:g}: {target['met']}")


if __name__ == "__main__":
    main()

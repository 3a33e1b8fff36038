"""The planner against a textbook CasADi collocation and rockit's DirectCollocation of the same
problem, as ratios in one run, and the built-in scenes' solves against their targets.

The 8 m disc-avoidance problem: start (0, 0, 0), goal (8, 0, 0), T = 10 s, a disc at (4, 0.1) of
radius 1.0, robot radius 0.3, |v| ≤ 1.5, |ω| ≤ 2, minimum ∫ v² + ω² dt, Legendre degree 3.
``cold``: a fresh solve from the planner's own guess; ``warm``: a re-solve from the previous
solution after the disc moved 5 cm. The planner is timed with its default solver (Fatrop) and
with Ipopt. The textbook is the usual Opti transcription (straight-line guess, default Ipopt,
``expand``), its second solve timed, so building is not counted; rockit's likewise (``pip
install 'formation[bench]'``; skipped when it is not installed). ``--scenes`` also times
``crossing_turn``'s re-solves and ``corridor_bend``'s plan. Prints JSON with ``--json``."""

import argparse
import json
import statistics
import sys
import time
from pathlib import Path
from typing import Any

# Run as a script, this file's folder comes first on sys.path and its name hides the package.
sys.path[:] = [p for p in sys.path if Path(p or ".").resolve() != Path(__file__).parent.resolve()]

import casadi as ca  # noqa: E402
import numpy as np  # noqa: E402

from formation.control import Disc  # noqa: E402
from formation.planner import Mesh, Planner, PlanningProblem  # noqa: E402
from formation.planner.collocation import Collocation  # noqa: E402
from formation.planner.solvers import Solver  # noqa: E402
from formation.scenarios.jobs.pipeline import plan_leader  # noqa: E402
from formation.scenarios.spec.load import load_scenario  # noqa: E402

TARGETS = {
    "cold_over_rockit": 0.4,
    "warm_over_textbook": 0.06,
    "crossing_turn_over_textbook": 0.06,
    "corridor_bend_s": 5.0,
}
"""Issue 22's targets: ratios at most these, corridor_bend's plan at most 5 s."""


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


def textbook(intervals: int) -> tuple[float, float, float]:
    """(build and first solve seconds, solve seconds, cost) of an Opti direct collocation."""
    t0 = time.perf_counter()
    c = Collocation.of(3, "legendre")
    opti = ca.Opti()
    h = 10.0 / intervals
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
            f = ca.vertcat(uc[0, j - 1] * ca.cos(th), uc[0, j - 1] * ca.sin(th), uc[1, j - 1])
            opti.subject_to(h * f == xp)
            cost += c.weights[j] * h * ca.sumsqr(uc[:, j - 1])
            opti.subject_to((pts[j][0] - 4) ** 2 + (pts[j][1] - 0.1) ** 2 >= 1.3**2)
            opti.subject_to(opti.bounded(-1.5, uc[0, j - 1], 1.5))
            opti.subject_to(opti.bounded(-2, uc[1, j - 1], 2))
            opti.set_initial(xc[0, j - 1], 8 * (k + c.tau[j]) / intervals)
        opti.subject_to(sum(c.end[r] * pts[r] for r in range(4)) == x[:, k + 1])
    opti.set_initial(x[0, :], np.linspace(0, 8, intervals + 1))
    opti.minimize(cost)
    opti.solver("ipopt", {"print_time": False, "expand": True}, {"print_level": 0, "sb": "yes"})
    opti.solve()  # the first solve builds the solver: count it as building
    build = time.perf_counter() - t0
    t0 = time.perf_counter()
    solution = opti.solve()
    return build, time.perf_counter() - t0, float(solution.value(cost))


def rockit_ocp(
    base: PlanningProblem, horizon: float, pose: tuple[float, float, float], apex: float
) -> Any | None:
    """rockit's DirectCollocation, on ``base.mesh``'s intervals, of ``base``: its
    bounds, its one disc grown, its goal, over ``horizon`` s from ``pose`` (a parameter set to
    it), guessed along the straight way bent to ``y = apex`` halfway; None without rockit."""
    try:
        from rockit import (  # type: ignore[import-not-found,import-untyped,unused-ignore]
            DirectCollocation,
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
    ocp.solver("ipopt", {"ipopt.print_level": 0, "print_time": False, "ipopt.sb": "yes"})
    ocp.method(DirectCollocation(N=base.mesh.intervals, degree=3, scheme="legendre"))
    ocp.set_value(start, list(pose))
    return ocp


def rockit_solve(intervals: int) -> tuple[float, float] | None:
    """(solve seconds, cost) of rockit's DirectCollocation of the problem, its second solve
    timed; None without rockit."""
    base = problem(intervals)
    ocp = rockit_ocp(base, base.duration, base.start, apex=-1.5)
    if ocp is None:
        return None
    ocp.solve()  # the build and a first solve, not timed
    clock = time.perf_counter()
    solution = ocp.solve()
    seconds = time.perf_counter() - clock
    return seconds, float(solution.value(ocp.objective))


def planner_times(intervals: int, repeat: int, solver: Solver | None) -> dict[str, Any]:
    """Median cold and warm solve seconds of the planner with ``solver`` (None: its default)."""
    t0 = time.perf_counter()
    planner = Planner(problem(intervals), solver=solver)
    build = time.perf_counter() - t0
    cold_times, warm_times = [], []
    for _ in range(repeat):
        t0 = time.perf_counter()
        cold = planner.solve(problem(intervals))
        cold_times.append(time.perf_counter() - t0)
        t0 = time.perf_counter()
        warm = planner.solve(problem(intervals, dx=0.05), warm=cold)
        warm_times.append(time.perf_counter() - t0)
    return {
        "solver": cold.solver.value,
        "build_s": build,
        "cold_s": statistics.median(cold_times),
        "cold_iterations": cold.iterations,
        "cold_cost": cold.cost,
        "warm_s": statistics.median(warm_times),
        "warm_iterations": warm.iterations,
        "clearance_m": cold.clearance if cold.clearance is not None else float("nan"),
    }


def scenes() -> dict[str, float]:
    """crossing_turn's median re-solve and corridor_bend's plan (build and solve), seconds."""
    turn = plan_leader(load_scenario("crossing_turn"))
    assert turn.receding is not None
    t0 = time.perf_counter()
    plan_leader(load_scenario("corridor_bend"))
    return {
        "crossing_turn_replan_median_s": statistics.median(turn.receding.solve_times),
        "crossing_turn_replans": len(turn.receding.solve_times),
        "corridor_bend_s": time.perf_counter() - t0,
    }


def main() -> None:
    parser = argparse.ArgumentParser(description=__doc__)
    parser.add_argument("--intervals", type=int, default=50)
    parser.add_argument("--repeat", type=int, default=5)
    parser.add_argument("--json", action="store_true")
    parser.add_argument("--scenes", action="store_true", help="also time the built-in scenes")
    parser.add_argument("--out", type=Path, help="also write the JSON here")
    args = parser.parse_args()

    runs = [textbook(args.intervals) for _ in range(args.repeat)]
    tb_build = statistics.median(r[0] for r in runs)
    tb_solve = statistics.median(r[1] for r in runs)
    tb_cost = runs[0][2]

    planner = planner_times(args.intervals, args.repeat, None)
    result: dict[str, object] = {
        "intervals": args.intervals,
        "textbook": {"build_s": tb_build, "solve_s": tb_solve, "cost": tb_cost},
        "planner": planner,
        "ipopt": planner_times(args.intervals, args.repeat, Solver.IPOPT),
        "cold_over_textbook": planner["cold_s"] / tb_solve,
        "warm_over_textbook": planner["warm_s"] / tb_solve,
    }
    found = rockit_solve(args.intervals)
    if found is not None:
        result["rockit"] = {"solve_s": found[0], "cost": found[1]}
        result["cold_over_rockit"] = planner["cold_s"] / found[0]
    if args.scenes:
        timed = scenes()
        result["scenes"] = timed
        result["crossing_turn_over_textbook"] = timed["crossing_turn_replan_median_s"] / tb_solve
        result["corridor_bend_s"] = timed["corridor_bend_s"]
    result["targets"] = {
        name: {"at_most": limit, "met": bool(result[name] <= limit)}  # type: ignore[operator]
        for name, limit in TARGETS.items()
        if name in result
    }
    if args.out is not None:
        args.out.write_text(json.dumps(result, indent=2) + "\n")
    if args.json:
        print(json.dumps(result, indent=2))
        return
    ms = 1e3
    ipopt = result["ipopt"]
    assert isinstance(ipopt, dict)
    print(f"textbook  build {tb_build * ms:7.1f} ms  solve {tb_solve * ms:7.1f} ms")
    for name, p in (("planner", planner), ("ipopt", ipopt)):
        print(
            f"{name:9s} build {p['build_s'] * ms:7.1f} ms  cold  {p['cold_s'] * ms:7.1f} ms  "
            f"warm (disc moved 5 cm) {p['warm_s'] * ms:7.1f} ms  ({p['solver']})"
        )
    print(f"costs     textbook {tb_cost:.6f}  planner {planner['cold_cost']:.6f}")
    for name, target in result["targets"].items():  # type: ignore[attr-defined]
        print(f"{name:28s} {result[name]:8.3f}  target <= {target['at_most']:g}: {target['met']}")


if __name__ == "__main__":
    main()

"""The planner against a textbook CasADi collocation of the same problem, as ratios in one run.

The 8 m disc-avoidance problem: start (0, 0, 0), goal (8, 0, 0), T = 10 s, a disc at (4, 0.1) of
radius 1.0, robot radius 0.3, |v| ≤ 1.5, |ω| ≤ 2, minimum ∫ v² + ω² dt, Legendre degree 3.
``cold``: a fresh solve from the planner's own guess; ``warm``: a re-solve from the previous
solution after the disc moved 5 cm. The textbook is the usual Opti transcription (straight-line
guess, default Ipopt, ``expand``), its second solve timed, so building is not counted.
Prints JSON with ``--json``."""

import argparse
import json
import statistics
import sys
import time
from pathlib import Path

# Run as a script, this file's folder comes first on sys.path and its name hides the package.
sys.path[:] = [p for p in sys.path if Path(p or ".").resolve() != Path(__file__).parent.resolve()]

import casadi as ca  # noqa: E402
import numpy as np  # noqa: E402

from formation.control import Disc  # noqa: E402
from formation.planner import Mesh, Planner, PlanningProblem  # noqa: E402
from formation.planner.collocation import Collocation  # noqa: E402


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


def main() -> None:
    parser = argparse.ArgumentParser(description=__doc__)
    parser.add_argument("--intervals", type=int, default=50)
    parser.add_argument("--repeat", type=int, default=5)
    parser.add_argument("--json", action="store_true")
    parser.add_argument("--out", type=Path, help="also write the JSON here")
    args = parser.parse_args()

    runs = [textbook(args.intervals) for _ in range(args.repeat)]
    tb_build = statistics.median(r[0] for r in runs)
    tb_solve = statistics.median(r[1] for r in runs)
    tb_cost = runs[0][2]

    t0 = time.perf_counter()
    planner = Planner(problem(args.intervals))
    build = time.perf_counter() - t0
    cold_times, warm_times = [], []
    for _ in range(args.repeat):
        t0 = time.perf_counter()
        cold = planner.solve(problem(args.intervals))
        cold_times.append(time.perf_counter() - t0)
        t0 = time.perf_counter()
        warm = planner.solve(problem(args.intervals, dx=0.05), warm=cold)
        warm_times.append(time.perf_counter() - t0)
    result = {
        "intervals": args.intervals,
        "textbook": {"build_s": tb_build, "solve_s": tb_solve, "cost": tb_cost},
        "planner": {
            "build_s": build,
            "cold_s": statistics.median(cold_times),
            "cold_iterations": cold.iterations,
            "cold_cost": cold.cost,
            "warm_s": statistics.median(warm_times),
            "warm_iterations": warm.iterations,
            "clearance_m": cold.clearance,
        },
    }
    result["cold_over_textbook"] = result["planner"]["cold_s"] / tb_solve
    result["warm_over_textbook"] = result["planner"]["warm_s"] / tb_solve
    if args.out is not None:
        args.out.write_text(json.dumps(result, indent=2) + "\n")
    if args.json:
        print(json.dumps(result, indent=2))
        return
    p = result["planner"]
    ms = 1e3
    print(f"textbook  build {tb_build * ms:7.1f} ms  solve {tb_solve * ms:7.1f} ms")
    print(f"planner   build {build * ms:7.1f} ms  cold  {p['cold_s'] * ms:7.1f} ms")
    print(f"          warm (disc moved 5 cm) {p['warm_s'] * ms:7.1f} ms")
    print(f"costs     textbook {tb_cost:.6f}  planner {p['cold_cost']:.6f}")
    cold, warm = result["cold_over_textbook"], result["warm_over_textbook"]
    print(f"ratios    cold {cold:.2f}x  warm {warm:.2f}x")


if __name__ == "__main__":
    main()

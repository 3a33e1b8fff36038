"""Receding-horizon re-solves of the 50-interval disc problem (``planner_speed.py``'s: from
(0, 0, 0) to (8, 0, 0) in 10 s round a 1 m disc), in one run: the planner cold (a fresh
guess), the planner warm (from its previous plan shifted in time, as ``[planner] replan``
does), and rockit's direct collocation of the same problem (``pip install
'formation[bench]'``; skipped when it is not installed), each re-solve from where the leader
is on the previous plan, every ``--every`` s. Wall-clock per re-solve, median and max; JSON."""

import argparse
import json
import statistics
import sys
import time
from dataclasses import replace
from pathlib import Path
from typing import Any

sys.path[:] = [p for p in sys.path if Path(p or ".").resolve() != Path(__file__).parent.resolve()]

import casadi as ca  # noqa: E402

from formation.planner import Planner  # noqa: E402
from formation.planner.problem import PlanningProblem  # noqa: E402
from formation.planner.receding import Replanning, plan_receding  # noqa: E402


def problem(intervals: int) -> PlanningProblem:
    """``planner_speed.py``'s problem (loaded from its file: this folder is off sys.path)."""
    import importlib.util

    spec = importlib.util.spec_from_file_location(
        "planner_speed", Path(__file__).with_name("planner_speed.py")
    )
    assert spec is not None and spec.loader is not None
    module = importlib.util.module_from_spec(spec)
    spec.loader.exec_module(module)
    made: PlanningProblem = module.problem(intervals)
    return made


def _summary(times: list[float]) -> dict[str, float]:
    return {"median_s": statistics.median(times), "max_s": max(times), "count": len(times)}


def rockit_times(
    starts: list[tuple[float, tuple[float, float, float]]],
) -> tuple[list[float], list[float]] | None:
    """Wall-clock of rockit re-solves from each ``(t, pose)``, the problem built once with
    the start as a parameter (each horizon its own build, not timed)."""
    try:
        from rockit import (  # type: ignore[import-not-found,import-untyped,unused-ignore]
            DirectCollocation,
            Ocp,
        )
    except ImportError:
        return None
    base = problem(50)
    times: list[float] = []
    failed: list[float] = []
    for t, pose in starts:
        ocp = Ocp(T=base.duration - t)
        x, y, th = ocp.state(), ocp.state(), ocp.state()
        v, w = ocp.control(), ocp.control()
        ocp.set_der(x, v * ca.cos(th))
        ocp.set_der(y, v * ca.sin(th))
        ocp.set_der(th, w)
        ocp.add_objective(ocp.integral(v**2 + w**2))
        ocp.subject_to(-1.5 <= (v <= 1.5))  # noqa: SIM300 (rockit's double bound)
        ocp.subject_to(-2.0 <= (w <= 2.0))  # noqa: SIM300
        start = ocp.parameter(3)
        ocp.subject_to(ocp.at_t0(ca.vertcat(x, y, th)) == start)
        ocp.subject_to(ocp.at_tf(ca.vertcat(x, y, th)) == ca.vertcat(*base.goal))
        disc = base.obstacles[0]
        grown = base.grown_radius(disc)
        ocp.subject_to((x - disc.center[0]) ** 2 + (y - disc.center[1]) ** 2 >= grown**2)
        ocp.set_initial(x, pose[0] + (base.goal[0] - pose[0]) * ocp.t / ocp.T)
        ocp.set_initial(y, pose[1] + (1.5 - pose[1]) * ca.sin(ca.pi * ocp.t / ocp.T))
        ocp.solver("ipopt", {"ipopt.print_level": 0, "print_time": False, "ipopt.sb": "yes"})
        ocp.method(DirectCollocation(N=50, degree=3, scheme="legendre"))
        ocp.set_value(start, list(pose))
        try:
            ocp.solve()  # the build and a first solve, not timed
            clock = time.perf_counter()
            ocp.solve()
        except RuntimeError:  # Ipopt found no solution: counted, not timed
            failed.append(t)
            continue
        times.append(time.perf_counter() - clock)
    return times, failed


def main() -> None:
    parser = argparse.ArgumentParser(description=__doc__)
    parser.add_argument("--every", type=float, default=0.5)
    parser.add_argument("--rockit-solves", type=int, default=6)
    args = parser.parse_args()
    base = problem(50)
    planner = Planner(base)
    receding = plan_receding(planner, base, Replanning(args.every), base.duration - 1.0)
    starts = []
    cold = []
    for plan, since in zip(receding.plans[:-1], receding.starts[:-1], strict=True):
        t = since + args.every
        x, y, heading = (float(v) for v in plan.pose_at([args.every])[0])
        pose = (x, y, heading)
        starts.append((t, pose))
        sub = replace(base, start=pose, duration=base.duration - t)
        clock = time.perf_counter()
        planner.solve(sub)
        cold.append(time.perf_counter() - clock)
    row: dict[str, Any] = {
        "intervals": 50,
        "every_s": args.every,
        "replans": receding.replans,
        "failures": receding.failures,
        "cold": _summary(cold),
        "warm": _summary(list(receding.solve_times)),
    }
    every = max(1, len(starts) // max(args.rockit_solves, 1))
    picked = starts[::every][: args.rockit_solves]
    found = rockit_times(picked)
    if found is not None and found[0]:
        rockit, failed = found
        row["rockit"] = _summary(rockit) | {"failed_at_s": failed}
        row["rockit_over_warm"] = row["rockit"]["median_s"] / row["warm"]["median_s"]
        row["rockit_over_cold"] = row["rockit"]["median_s"] / row["cold"]["median_s"]
    print(json.dumps(row, indent=2))


if __name__ == "__main__":
    main()

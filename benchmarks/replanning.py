"""Receding-horizon re-solves of the 50-interval disc problem (``planner_speed.py``'s: from
(0, 0, 0) to (8, 0, 0) in 10 s round a 1 m disc), in one run: the planner cold (a fresh
guess), the planner warm (from its previous plan shifted in time, as ``[planner] replan``
does), and rockit's direct collocation of the same problem (``pip install
'formation[bench]'``; skipped when it is not installed), each re-solve from where the leader
is on the previous plan, every ``--every`` s. Wall-clock per re-solve, median and max, and CPU
time (``time.process_time``) per re-solve, median, rockit's over the planner's as ratios of the
CPU medians. Then ``crossing_turn``'s
receding plan (a built-in, its footprint planner replanning every 0.5 s from where the driven
leader measures itself), its build not timed: its re-solves' wall-clock and CPU medians, and
its CPU time per re-solve (median of ``--turns`` runs' means); and, robust to the machine's
load, each of the last run's warm re-solves solved again ``--repeats`` times from its own
warm start (its plan in force shifted), the least CPU time of each, their median. JSON."""

import argparse
import functools
import json
import statistics
import sys
import time
from dataclasses import replace
from pathlib import Path
from typing import Any

sys.path[:] = [p for p in sys.path if Path(p or ".").resolve() != Path(__file__).parent.resolve()]


from formation.planner import Planner  # noqa: E402
from formation.planner.footprint import FootprintPlanner, footprint_of  # noqa: E402
from formation.planner.problem import PlanningProblem  # noqa: E402
from formation.planner.receding import (  # noqa: E402
    RecedingPlan,
    Replanning,
    _shifted,
    plan_receding,
)
from formation.planner.result import PlanResult  # noqa: E402
from formation.scenarios.jobs.pipeline import plan_leader  # noqa: E402
from formation.scenarios.spec.load import load_scenario  # noqa: E402


@functools.cache
def _speed() -> Any:
    """``planner_speed.py`` (loaded from its file: this folder is off sys.path)."""
    import importlib.util

    spec = importlib.util.spec_from_file_location(
        "planner_speed", Path(__file__).with_name("planner_speed.py")
    )
    assert spec is not None and spec.loader is not None
    module = importlib.util.module_from_spec(spec)
    spec.loader.exec_module(module)
    return module


def problem(intervals: int) -> PlanningProblem:
    """``planner_speed.py``'s problem."""
    made: PlanningProblem = _speed().problem(intervals)
    return made


def _summary(times: list[float], cpu: list[float] | None = None) -> dict[str, float]:
    found = {"median_s": statistics.median(times), "max_s": max(times), "count": len(times)}
    if cpu is not None:
        found["cpu_median_s"] = statistics.median(cpu)
    return found


def replayed(
    planner: Planner, problem: PlanningProblem, receding: RecedingPlan, repeats: int
) -> list[float]:
    """Per re-solve of ``receding`` that followed a plan, the least CPU time (s) of
    ``repeats`` solves of its problem (``problem`` from the plan's start, over its horizon,
    among the discs as predicted then) from the plan before it shifted."""
    least = []
    plans, starts = receding.plans, receding.starts
    for i in range(1, len(plans)):
        before, plan, since, t = plans[i - 1], plans[i], starts[i - 1], starts[i]
        if not (isinstance(before, PlanResult) and isinstance(plan, PlanResult)):
            continue
        x, y, heading = (float(v) for v in plan.state[0, :3])
        sub = replace(
            problem,
            start=(x, y, heading),
            duration=plan.duration,
            obstacles=receding.predictions[i],
        )
        warm = _shifted(planner, before, t - since, sub)
        times = []
        for _ in range(repeats):
            used = time.process_time()
            planner.solve(sub, warm=warm)
            times.append(time.process_time() - used)
        least.append(min(times))
    return least


def crossing_turn(runs: int, repeats: int) -> dict[str, Any]:
    """``crossing_turn``'s re-solves over ``runs`` receding plans (a first, untimed, builds the
    planner): per run the median wall clock and CPU time of its re-solves and their mean CPU
    time; the medians of those over the runs; and the last run's re-solves replayed
    (:func:`replayed`)."""
    scenario = load_scenario("crossing_turn")
    plan_leader(scenario)
    walls, cpus, means = [], [], []
    replans = compared = failures = 0
    receding: RecedingPlan | None = None
    for _ in range(runs):
        receding = plan_leader(scenario).receding
        assert receding is not None
        walls.append(statistics.median(receding.solve_times))
        cpus.append(statistics.median(receding.cpu_times))
        means.append(statistics.fmean(receding.cpu_times))
        replans, compared, failures = receding.replans, receding.compared, receding.failures
    assert receding is not None and scenario.planning is not None
    footprint = footprint_of(scenario.formation, scenario.initial_poses())
    planner = FootprintPlanner(scenario.planning, footprint=footprint)
    least = replayed(planner, scenario.planning, receding, repeats)
    return {
        "runs": runs,
        "replans": replans,
        "compared": compared,
        "failures": failures,
        "median_s": statistics.median(walls),
        "cpu_median_s": statistics.median(cpus),
        "cpu_per_replan_s": statistics.median(means),
        "replayed": len(least),
        "repeats": repeats,
        "replayed_cpu_median_s": statistics.median(least),
    }


def rockit_times(
    starts: list[tuple[float, tuple[float, float, float]]],
) -> tuple[list[float], list[float], list[float]] | None:
    """Wall-clock and CPU time of rockit re-solves from each ``(t, pose)``, the problem built
    once with the start as a parameter (each horizon its own build, not timed)."""
    base = problem(50)
    times: list[float] = []
    cpu: list[float] = []
    failed: list[float] = []
    for t, pose in starts:
        ocp = _speed().rockit_ocp(base, base.duration - t, pose, apex=1.5)
        if ocp is None:
            return None
        try:
            ocp.solve()  # the build and a first solve, not timed
            clock, used = time.perf_counter(), time.process_time()
            ocp.solve()
        except RuntimeError:  # Ipopt found no solution: counted, not timed
            failed.append(t)
            continue
        times.append(time.perf_counter() - clock)
        cpu.append(time.process_time() - used)
    return times, cpu, failed


def main() -> None:
    parser = argparse.ArgumentParser(description=__doc__)
    parser.add_argument("--every", type=float, default=0.5)
    parser.add_argument("--rockit-solves", type=int, default=6)
    parser.add_argument("--turns", type=int, default=5, help="crossing_turn's timed runs")
    parser.add_argument(
        "--repeats", type=int, default=5, help="solves of each replayed crossing_turn re-solve"
    )
    parser.add_argument("--out", type=Path, help="also write the JSON here")
    args = parser.parse_args()
    base = problem(50)
    planner = Planner(base)
    receding = plan_receding(planner, base, Replanning(args.every), base.duration - 1.0)
    starts = []
    cold, cold_cpu = [], []
    for plan, since in zip(receding.plans[:-1], receding.starts[:-1], strict=True):
        t = since + args.every
        x, y, heading = (float(v) for v in plan.pose_at([args.every])[0])
        pose = (x, y, heading)
        starts.append((t, pose))
        sub = replace(base, start=pose, duration=base.duration - t)
        clock, cpu = time.perf_counter(), time.process_time()
        planner.solve(sub)
        cold.append(time.perf_counter() - clock)
        cold_cpu.append(time.process_time() - cpu)
    row: dict[str, Any] = {
        "intervals": 50,
        "every_s": args.every,
        "replans": receding.replans,
        "failures": receding.failures,
        "cold": _summary(cold, cold_cpu),
        "warm": _summary(list(receding.solve_times), list(receding.cpu_times)),
    }
    every = max(1, len(starts) // max(args.rockit_solves, 1))
    picked = starts[::every][: args.rockit_solves]
    found = rockit_times(picked)
    if found is not None and found[0]:
        rockit, rockit_cpu, failed = found
        row["rockit"] = _summary(rockit, rockit_cpu) | {"failed_at_s": failed}
        for side in ("warm", "cold"):  # CPU-time ratios of the medians
            row[f"rockit_over_{side}"] = row["rockit"]["cpu_median_s"] / row[side]["cpu_median_s"]
    row["crossing_turn"] = crossing_turn(args.turns, args.repeats)
    text = json.dumps(row, indent=2)
    print(text)
    if args.out is not None:
        args.out.write_text(text + "\n")


if __name__ == "__main__":
    main()

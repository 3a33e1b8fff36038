"""Compute time against team size for both approaches of ``formation compare``: the centralized
plan of every robot until one solve passes ``--limit`` seconds (60; Ipopt is stopped at
``--stop`` times that, 3), and the leader plan plus the feedback rollout up to ``--max-robots``
(1001: a leader and 1000 followers, the V of ``formation compare``, a tree of depth one).
Building the NLPs and compiling the rollouts is timed apart. Each row goes to stderr as it is
measured; the JSON goes to stdout at the end."""

import argparse
import json
import sys
import time
from typing import Any

from formation.planner import PlanError
from formation.scenarios.jobs.compare import (
    at_shape,
    centralized_run,
    feedback_run,
    v_formation,
)

CENTRALIZED_SIZES = (2, 3, 6, 12, 18, 24, 30, 36, 42, 48)
FEEDBACK_SIZES = (2, 3, 6, 12, 24, 48, 101, 201, 501, 1001)


def _row(kind: str, row: dict[str, Any]) -> dict[str, Any]:
    print(f"{kind}: {json.dumps(row)}", file=sys.stderr, flush=True)
    return row


def centralized(limit: float, stop: float, intervals: int) -> list[dict[str, Any]]:
    rows = []
    for robots in CENTRALIZED_SIZES:
        formation = v_formation(robots)
        t0 = time.perf_counter()
        try:
            plan, _ = centralized_run(formation, at_shape(formation), intervals, stop * limit)
        except PlanError as e:
            wall = time.perf_counter() - t0
            rows.append(_row("centralized", {"robots": robots, "status": e.status, "wall_s": wall}))
            break
        row = {
            "robots": robots,
            "solve_s": plan.solve_time_s,
            "build_s": plan.build_time_s,
            "iterations": plan.iterations,
            "status": plan.status,
            "wall_s": time.perf_counter() - t0,
        }
        rows.append(_row("centralized", row))
        if plan.solve_time_s > limit:
            break
    return rows


def feedback(max_robots: int, intervals: int) -> list[dict[str, Any]]:
    rows = []
    for robots in (n for n in FEEDBACK_SIZES if n <= max_robots):
        formation = v_formation(robots)
        plan_s, rollout_s, build_s, trajectory = feedback_run(
            formation, at_shape(formation), intervals
        )
        row = {
            "robots": robots,
            "seconds": plan_s + rollout_s,
            "plan_s": plan_s,
            "rollout_s": rollout_s,
            "build_and_compile_s": build_s,
            "steps": len(trajectory.t) - 1,
        }
        rows.append(_row("feedback", row))
    return rows


def main() -> None:
    parser = argparse.ArgumentParser(description=__doc__)
    parser.add_argument("--limit", type=float, default=60.0)
    parser.add_argument("--stop", type=float, default=3.0)
    parser.add_argument("--max-robots", type=int, default=1001)
    parser.add_argument("--intervals", type=int, default=30)
    parser.add_argument("--skip-centralized", action="store_true")
    args = parser.parse_args()
    rows = [] if args.skip_centralized else centralized(args.limit, args.stop, args.intervals)
    both = {"centralized": rows, "feedback": feedback(args.max_robots, args.intervals)}
    print(json.dumps(both, indent=2))


if __name__ == "__main__":
    main()

"""Compute time against team size for both approaches of ``formation compare``: the centralized
plan of every robot until one solve passes ``--limit`` seconds (60), and the leader plan plus
the feedback rollout up to ``--max-robots`` (1001: a leader and 1000 followers in a tree).
Building the NLPs and compiling the rollouts is timed apart. Prints JSON."""

import argparse
import json
import sys
import time
from pathlib import Path

# Run as a script, this file's folder comes first on sys.path and benchmarks/planner.py would
# hide the planner package.
sys.path[:] = [p for p in sys.path if Path(p or ".").resolve() != Path(__file__).parent.resolve()]

from scenarios.compare import (  # noqa: E402
    at_shape,
    centralized_run,
    feedback_run,
    v_formation,
)

CENTRALIZED_SIZES = (2, 3, 6, 12, 18, 24, 36, 48)
FEEDBACK_SIZES = (2, 3, 6, 12, 24, 48, 101, 201, 501, 1001)


def main() -> None:
    parser = argparse.ArgumentParser(description=__doc__)
    parser.add_argument("--limit", type=float, default=60.0)
    parser.add_argument("--max-robots", type=int, default=1001)
    parser.add_argument("--intervals", type=int, default=30)
    args = parser.parse_args()
    centralized = []
    for robots in CENTRALIZED_SIZES:
        formation = v_formation(robots)
        print(f"centralized, {robots} robots ...", file=sys.stderr, flush=True)
        t0 = time.perf_counter()
        plan, _ = centralized_run(formation, at_shape(formation), args.intervals)
        centralized.append(
            {
                "robots": robots,
                "solve_s": plan.solve_time_s,
                "build_s": plan.build_time_s,
                "iterations": plan.iterations,
                "status": plan.status,
                "wall_s": time.perf_counter() - t0,
            }
        )
        if plan.solve_time_s > args.limit:
            break
    feedback = []
    for robots in (n for n in FEEDBACK_SIZES if n <= args.max_robots):
        formation = v_formation(robots)
        print(f"feedback, {robots} robots ...", file=sys.stderr, flush=True)
        plan_s, rollout_s, build_s, trajectory = feedback_run(formation, at_shape(formation))
        feedback.append(
            {
                "robots": robots,
                "seconds": plan_s + rollout_s,
                "plan_s": plan_s,
                "rollout_s": rollout_s,
                "build_and_compile_s": build_s,
                "steps": len(trajectory.t) - 1,
            }
        )
    print(json.dumps({"centralized": centralized, "feedback": feedback}, indent=2))


if __name__ == "__main__":
    main()

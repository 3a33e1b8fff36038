"""``crossing_turn`` planned once (``planner.replan = 0``), with the robots' safety filter on (the
default) and off: the contacts, the smallest robot–obstacle and robot–robot gaps (m), and how far
the filter moved the lead robot off its tracked plan (m). The plan drives into the disc; what
the filter makes of that is what docs/planner.md and README.md quote. Prints JSON; ``--out
FILE`` also writes it (``benchmarks/results/crossing_turn_once.json``)."""

import argparse
import tomllib
from importlib import resources
from pathlib import Path
from typing import Any

from results_file import report

from formation.scenarios import run
from formation.scenarios.spec.schema import parse_scenario
from formation.scenarios.sweep.grammar import apply


def planned_once(*, filtered: bool) -> dict[str, Any]:
    """The summary's numbers of ``crossing_turn`` planned once, its filter on or off."""
    text = resources.files("formation.scenarios").joinpath("crossing_turn.toml").read_text()
    data = tomllib.loads(text)
    apply(data, "planner.replan", 0)
    apply(data, "safety_filter.enabled", filtered)
    summary = run(parse_scenario(data, "crossing_turn.toml")).summary
    assert summary.plan is not None and summary.plan.leader_deviation_m is not None
    return {
        "collisions": summary.collisions,
        "min_robot_obstacle_m": summary.min_clearance.robot_obstacle,
        "min_robot_robot_m": summary.min_clearance.robot_robot,
        "leader_deviation_m": summary.plan.leader_deviation_m,
    }


def main() -> None:
    parser = argparse.ArgumentParser(description=__doc__)
    parser.add_argument("--out", type=Path, help="also write the JSON here")
    args = parser.parse_args()
    report({"filter_on": planned_once(filtered=True), "filter_off": planned_once(filtered=False)},
           args.out)  # fmt: skip


if __name__ == "__main__":
    main()

"""Monte-Carlo replanning: ``--seeds`` (200) random-walk crossings (``crossing_walk.toml``,
a disc on a seeded random walk towards the formation's path), each planned once among the
prediction made at the start and replanned at 1, 2, 5 and 10 Hz, through the sweep machinery
(``formation sweep``'s: a local Dask cluster, or ``--scheduler ADDRESS``). Per setting: the
rate of runs in which some robot touched the disc or another robot, the smallest robot–disc
gap (median, 5th percentile, least) and the leader's cost as driven (median); JSON, and with
``--figure`` a figure of every run's gap and cost."""

import argparse
import math
import sys
import time
from pathlib import Path
from typing import Any

import numpy as np
from matplotlib.figure import Figure
from results_file import report

from formation.scenarios.spec.load import parse_toml
from formation.scenarios.sweep import Outcome, Status, execute, parse_axis, plan_sweep

HERE = Path(__file__).parent
SCENARIO = HERE / "crossing_walk.toml"
RATES_HZ = (0.0, 1.0, 2.0, 5.0, 10.0)
"""0: planned once."""


def _label(rate: float) -> str:
    return "once" if rate == 0 else f"{rate:g} Hz"


def setting_row(rate: float, outcomes: list[Outcome]) -> dict[str, Any]:
    ok = [o for o in outcomes if o.status is Status.OK]
    gaps = np.array([o.min_robot_obstacle_m for o in ok])
    costs = np.array([o.leader_cost for o in ok])
    return {
        "setting": _label(rate),
        "replan_hz": rate,
        "runs": len(outcomes),
        "failed": len(outcomes) - len(ok),
        "contact_rate": sum(o.collisions > 0 for o in ok) / max(len(ok), 1),
        "gap_median_m": float(np.median(gaps)) if ok else math.nan,
        "gap_p5_m": float(np.percentile(gaps, 5)) if ok else math.nan,
        "gap_min_m": float(gaps.min()) if ok else math.nan,
        "cost_median": float(np.median(costs)) if ok else math.nan,
        "seconds_median": float(np.median([o.wall_time_s for o in ok])) if ok else math.nan,
    }


def figure(
    rows: list[dict[str, Any]], gaps: list[list[float]], costs: list[list[float]], path: Path
) -> None:
    fig = Figure(figsize=(9.0, 3.6), layout="constrained")
    ax_gap, ax_cost = fig.subplots(1, 2)
    labels = [r["setting"] for r in rows]
    rng = np.random.default_rng(0)
    for i, (gap, cost) in enumerate(zip(gaps, costs, strict=True)):
        x = i + rng.uniform(-0.15, 0.15, len(gap))
        ax_gap.plot(x, gap, ".", color="tab:blue", alpha=0.4, markersize=3)
        ax_cost.plot(x, cost, ".", color="tab:green", alpha=0.4, markersize=3)
    ax_gap.axhline(0.0, color="tab:red", linewidth=1.0, label="contact")
    for ax, what in (
        (ax_gap, "least robot–disc gap (m)"),
        (ax_cost, "leader's cost as driven, ∫ v² + ω² dt"),
    ):
        ax.set_xticks(range(len(labels)), labels)
        ax.set_xlabel("replanning")
        ax.set_ylabel(what)
    for i, row in enumerate(rows):
        ax_gap.annotate(
            f"{100 * row['contact_rate']:.0f} %",
            (i, 1.0),
            xycoords=("data", "axes fraction"),
            ha="center",
            va="top",
            fontsize=8,
        )
    ax_gap.legend(loc="lower right", fontsize=8)
    fig.suptitle(f"{rows[0]['runs']} random-walk crossings per setting (% of runs with a contact)")
    fig.savefig(path, dpi=120)


def positive_int(text: str) -> int:
    """An argparse type: a whole number of at least 1."""
    try:
        value = int(text)
    except ValueError:
        raise argparse.ArgumentTypeError(f"must be a whole number (got {text!r})") from None
    if value < 1:
        raise argparse.ArgumentTypeError(f"must be at least 1 (got {value})")
    return value


def main(argv: list[str] | None = None) -> None:
    parser = argparse.ArgumentParser(description=__doc__)
    parser.add_argument("--seeds", type=positive_int, default=200)
    parser.add_argument("--scheduler", help="a Dask scheduler's address (default: local)")
    parser.add_argument(
        "--workers", type=positive_int, help="local workers (default: one per core)"
    )
    parser.add_argument("--out", type=Path, help="also write the JSON here")
    parser.add_argument("--figure", type=Path, help="write the figure here")
    args = parser.parse_args(argv)
    periods = ",".join("0" if r == 0 else repr(1 / r) for r in RATES_HZ)
    seeds = ",".join(str(s) for s in range(args.seeds))
    axes = [parse_axis(f"planner.replan={periods}"), parse_axis(f"obstacles[0].walk.seed={seeds}")]
    source = str(SCENARIO)
    sweep = plan_sweep(parse_toml(SCENARIO.read_text(), source), source, axes, 1)
    start = time.perf_counter()

    def progress(done: int, total: int) -> None:
        print(f"{done}/{total} runs, {time.perf_counter() - start:.0f} s", file=sys.stderr)

    outcomes = execute(sweep, args.scheduler, args.workers, progress)
    rows, gaps, costs = [], [], []
    for i, rate in enumerate(RATES_HZ):
        group = outcomes[i * args.seeds : (i + 1) * args.seeds]
        rows.append(setting_row(rate, group))
        ok = [o for o in group if o.status is Status.OK]
        gaps.append([o.min_robot_obstacle_m for o in ok])
        costs.append([o.leader_cost for o in ok])
    result = {
        "scenario": SCENARIO.name,
        "seeds": args.seeds,
        "wall_time_s": time.perf_counter() - start,
        "where": args.scheduler or "local cluster",
        "rows": rows,
    }
    if args.figure is not None:
        figure(rows, gaps, costs, args.figure)
    report(result, args.out)


if __name__ == "__main__":
    main()

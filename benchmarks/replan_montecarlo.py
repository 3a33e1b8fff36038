"""Monte-Carlo replanning: ``--seeds`` (200) random-walk crossings (``crossing_walk.toml``,
a disc on a seeded random walk towards the formation's path), each planned once among the
prediction made at the start and replanned at 1, 2, 5 and 10 Hz. The runs go in batches of
``--batch`` seeds of one rate to ``--workers`` processes forked from this one (each starts
with the engine loaded and keeps its planner's builds across its batches), seed by seed
across the rates, so that stopped at any time the rates have about as many seeds done. Each
finished run is appended to its rate's partial file in ``--partial`` (one JSON line a run),
and a rerun resumes from them (``--fresh`` starts anew). The report covers the seeds done at
every rate, equally: per setting the rate of runs in which some robot touched the disc or
another robot, the smallest robot–disc and robot–robot gaps, the leader's cost as driven,
CPU time a run, and the seeds of every contact and failure; JSON, and with ``--figure`` a
figure of every run's gap and cost."""

import argparse
import copy
import json
import math
import os
import sys
import time
from collections.abc import Callable
from dataclasses import asdict, dataclass
from pathlib import Path
from typing import Any

import numpy as np
from matplotlib.figure import Figure
from results_file import report

from formation.scenarios.spec.load import parse_toml
from formation.scenarios.spec.schema import parse_scenario
from formation.scenarios.sweep import Outcome, Status
from formation.scenarios.sweep.grammar import apply
from formation.scenarios.sweep.pool import Died, Raised, run_batches
from formation.scenarios.sweep.runner import run_scenario

HERE = Path(__file__).parent
SCENARIO = HERE / "crossing_walk.toml"
PARTIAL = HERE.parent / "runs" / "replan_montecarlo"
RATES_HZ = (0.0, 1.0, 2.0, 5.0, 10.0)
"""0: planned once."""


def _label(rate: float) -> str:
    return "once" if rate == 0 else f"{rate:g} Hz"


@dataclass(frozen=True)
class Run:
    """One crossing: its walk ``seed``, the CPU time (s) its worker spent on it, and what it
    gave."""

    seed: int
    cpu_s: float
    outcome: Outcome

    def line(self) -> str:
        outcome = asdict(self.outcome) | {"status": self.outcome.status.value}
        return json.dumps({"seed": self.seed, "cpu_s": self.cpu_s, "outcome": outcome})

    @classmethod
    def parse(cls, line: str) -> "Run":
        data = json.loads(line)
        fields = data["outcome"] | {"status": Status(data["outcome"]["status"])}
        return cls(int(data["seed"]), float(data["cpu_s"]), Outcome(**fields))


def crossings(
    base: dict[str, Any], rate: float, seeds: list[int], until: float = math.inf
) -> list[Run]:
    """The crossings of walk ``seeds`` with the leader replanned at ``rate`` (Hz, 0: planned
    once), in turn, in this worker: one engine, and one build of the planner for them all;
    none begun after ``until`` (``time.time()``)."""
    runs = []
    for seed in seeds:
        if time.time() > until:
            break
        data = copy.deepcopy(base)
        apply(data, "planner.replan", 0.0 if rate == 0 else 1 / rate)
        apply(data, "obstacles[0].walk.seed", seed)
        start = time.process_time()
        outcome = run_scenario(parse_scenario(data, str(SCENARIO)))
        runs.append(Run(seed, time.process_time() - start, outcome))
    return runs


def _path(partial: Path, rate: float) -> Path:
    return partial / f"{_label(rate).replace(' ', '')}.jsonl"


def done_runs(partial: Path) -> dict[float, dict[int, Run]]:
    """The runs the partial files hold, by rate and seed (a torn last line is dropped)."""
    done: dict[float, dict[int, Run]] = {rate: {} for rate in RATES_HZ}
    for rate in RATES_HZ:
        path = _path(partial, rate)
        lines = path.read_text().splitlines() if path.exists() else []
        for line in lines:
            try:
                run = Run.parse(line)
            except (ValueError, KeyError, TypeError):
                continue
            done[rate][run.seed] = run
    return done


def batches(seeds: int, size: int, done: dict[float, dict[int, Run]]) -> list[tuple[Any, ...]]:
    """``(rate, seeds)`` of the runs not yet done, ``size`` seeds a batch, seed by seed across
    the rates."""
    out: list[tuple[Any, ...]] = []
    for first in range(0, seeds, size):
        for rate in RATES_HZ:
            todo = [s for s in range(first, min(first + size, seeds)) if s not in done[rate]]
            if todo:
                out.append((rate, todo))
    return out


def setting_row(rate: float, runs: list[Run]) -> dict[str, Any]:
    ok = [r for r in runs if r.outcome.status is Status.OK]
    gaps = np.array([r.outcome.min_robot_obstacle_m for r in ok])
    pairs = np.array([r.outcome.min_robot_robot_m for r in ok])
    costs = np.array([r.outcome.leader_cost for r in ok])
    contacts = [r for r in ok if r.outcome.collisions > 0]
    return {
        "setting": _label(rate),
        "replan_hz": rate,
        "runs": len(runs),
        "failed": len(runs) - len(ok),
        "contact_rate": len(contacts) / max(len(ok), 1),
        "gap_median_m": float(np.median(gaps)) if ok else math.nan,
        "gap_p5_m": float(np.percentile(gaps, 5)) if ok else math.nan,
        "gap_min_m": float(gaps.min()) if ok else math.nan,
        "robot_gap_min_m": float(np.nanmin(pairs)) if ok else math.nan,
        "cost_median": float(np.median(costs)) if ok else math.nan,
        "cpu_s_median": float(np.median([r.cpu_s for r in runs])) if runs else math.nan,
        "cpu_s_total": float(sum(r.cpu_s for r in runs)),
        "contacts": [
            {
                "seed": r.seed,
                "robot_obstacle_m": r.outcome.min_robot_obstacle_m,
                "robot_robot_m": r.outcome.min_robot_robot_m,
            }
            for r in contacts
        ],
        "failures": [
            {"seed": r.seed, "error": r.outcome.error}
            for r in runs
            if r.outcome.status is not Status.OK
        ],
    }


def figure(rows: list[dict[str, Any]], runs: list[list[Run]], path: Path) -> None:
    fig = Figure(figsize=(9.0, 3.6), layout="constrained")
    ax_gap, ax_cost = fig.subplots(1, 2)
    labels = [r["setting"] for r in rows]
    rng = np.random.default_rng(0)
    for i, group in enumerate(runs):
        ok = [r.outcome for r in group if r.outcome.status is Status.OK]
        x = i + rng.uniform(-0.15, 0.15, len(ok))
        ax_gap.plot(x, [o.min_robot_obstacle_m for o in ok], ".", color="tab:blue", alpha=0.4)
        ax_cost.plot(x, [o.leader_cost for o in ok], ".", color="tab:green", alpha=0.4)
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


def _recorder(partial: Path, total: int, done: int) -> Callable[[int, Any], None]:
    """What each finished batch calls: its runs appended to their rate's partial file, and a
    progress line."""
    start, count = time.perf_counter(), done

    def finished(_: int, result: Any) -> None:
        nonlocal count
        if isinstance(result, Died | Raised):
            print(f"a batch was lost: {result}", file=sys.stderr)
            return
        rate, runs = result
        if not runs:
            return
        with _path(partial, rate).open("a") as f:
            f.writelines(run.line() + "\n" for run in runs)
        count += len(runs)
        cpu = sum(r.cpu_s for r in runs)
        seeds = ",".join(str(r.seed) for r in runs)
        print(
            f"{count}/{total} runs, {time.perf_counter() - start:.0f} s: {_label(rate)} "
            f"seeds {seeds} took {cpu:.1f} s CPU",
            file=sys.stderr,
            flush=True,
        )

    return finished


def _add_wall(partial: Path, seconds: float) -> float:
    """The wall time (s) the runs in ``partial`` took, over every invocation, ``seconds`` more
    added."""
    path = partial / "wall_s"
    total = (float(path.read_text()) if path.exists() else 0.0) + seconds
    path.write_text(f"{total}\n")
    return total


def main(argv: list[str] | None = None) -> None:
    parser = argparse.ArgumentParser(description=__doc__)
    parser.add_argument("--seeds", type=positive_int, default=200)
    parser.add_argument(
        "--workers", type=positive_int, help="local workers (default: one per core)"
    )
    parser.add_argument("--batch", type=positive_int, default=2, help="seeds a batch")
    parser.add_argument("--partial", type=Path, default=PARTIAL, help="the partial files' folder")
    parser.add_argument("--fresh", action="store_true", help="drop the partial files first")
    parser.add_argument(
        "--stop-after", type=float, help="begin no run after this many seconds (then report)"
    )
    parser.add_argument("--report-only", action="store_true", help="run nothing: report")
    parser.add_argument("--out", type=Path, help="also write the JSON here")
    parser.add_argument("--figure", type=Path, help="write the figure here")
    args = parser.parse_args(argv)
    args.partial.mkdir(parents=True, exist_ok=True)
    if args.fresh:
        for rate in RATES_HZ:
            _path(args.partial, rate).unlink(missing_ok=True)
        (args.partial / "wall_s").unlink(missing_ok=True)
    base = parse_toml(SCENARIO.read_text(), str(SCENARIO))
    done = done_runs(args.partial)
    todo = batches(args.seeds, args.batch, done)
    total = len(RATES_HZ) * args.seeds
    wall = time.perf_counter()
    if todo and not args.report_only:
        workers = args.workers or len(os.sched_getaffinity(0))
        finished = _recorder(args.partial, total, total - sum(len(s) for _, s in todo))

        until = time.time() + (math.inf if args.stop_after is None else args.stop_after)

        def work(rate: float, seeds: list[int]) -> tuple[float, list[Run]]:
            return rate, crossings(base, rate, seeds, until)

        try:
            run_batches(work, todo, workers, finished)
        finally:
            _add_wall(args.partial, time.perf_counter() - wall)
        done = done_runs(args.partial)
    common = sorted(
        set.intersection(*(set(done[rate]) & set(range(args.seeds)) for rate in RATES_HZ))
    )
    groups = [[done[rate][s] for s in common] for rate in RATES_HZ]
    rows = [setting_row(rate, group) for rate, group in zip(RATES_HZ, groups, strict=True)]
    result = {
        "scenario": SCENARIO.name,
        "seeds_asked": args.seeds,
        "seeds": len(common),
        "seeds_done": {_label(rate): len(done[rate]) for rate in RATES_HZ},
        "cpu_time_s": sum(r["cpu_s_total"] for r in rows),
        "wall_time_s": _add_wall(args.partial, 0.0),
        "workers": args.workers or len(os.sched_getaffinity(0)),
        "rows": rows,
    }
    if args.figure is not None and common:
        figure(rows, groups, args.figure)
    report(result, args.out)


if __name__ == "__main__":
    main()

"""A sweep's results: the CSV of every rollout, the table by setting, and the figure."""

import csv
import math
from collections.abc import Sequence
from dataclasses import dataclass, fields
from pathlib import Path

import numpy as np

from formation.scenarios.sweep.grammar import Value
from formation.scenarios.sweep.outcome import Outcome, Status
from formation.scenarios.sweep.variants import Sweep


def outcome_fields() -> list[str]:
    return [f.name for f in fields(Outcome)]


def write_csv(path: Path, sweep: Sweep, outcomes: Sequence[Outcome]) -> None:
    names = outcome_fields()
    numbers = names[2:]  # after the status and the error
    with path.open("w", newline="", encoding="utf-8") as handle:
        writer = csv.writer(handle)
        writer.writerow([*(a.key for a in sweep.axes), "seed", *names])
        for variant, outcome in zip(sweep.variants, outcomes, strict=True):
            cells = [outcome.status.value, outcome.error or ""]
            cells += [getattr(outcome, name) for name in numbers]
            writer.writerow([*map(_cell, variant.values), variant.seed, *map(_cell, cells)])


def _cell(value: Value) -> str:
    """A CSV cell: a number that does not exist (a failed run's) is an empty cell, its reason
    in the row's ``status`` and ``error``."""
    if isinstance(value, float) and not math.isfinite(value):
        return ""
    return str(value).lower() if isinstance(value, bool) else str(value)


@dataclass(frozen=True)
class SettingRow:
    """Per setting: its label, runs, failed runs, the median and largest final shape error,
    the smallest robot–robot gap and the contacts over all its seeds."""

    label: str
    runs: int
    failed: int
    median_error: float
    max_error: float
    min_gap_m: float
    collisions: int

    @property
    def gap_text(self) -> str:
        """The smallest gap as the table shows it: "—" where no seed finished."""
        return "—" if math.isnan(self.min_gap_m) else f"{self.min_gap_m:.3f} m"


def table_lines(rows: Sequence[SettingRow]) -> list[str]:
    """The table ``formation sweep`` prints: a header, then a line per setting."""
    width = max((len(r.label) for r in rows), default=len("setting"))
    lines = [
        f"{'setting':<{width}} {'runs':>5} {'failed':>6} {'median err':>11} {'max err':>9} "
        f"{'min robot-robot':>15} {'contacts':>8}"
    ]
    for r in rows:
        lines.append(
            f"{r.label:<{width}} {r.runs:>5} {r.failed:>6} {r.median_error:>11.2e} "
            f"{r.max_error:>9.2e} {r.gap_text:>15} {r.collisions:>8}"
        )
    return lines


def _median(values: Sequence[float]) -> float:
    """NumPy's median of one or more ``values`` (NaN where one is NaN; the mean of the middle
    two of an even count, as it takes it), without the 16 ms of CPU its first call spends
    importing numpy.ma, nor the 15 ms the statistics module's import spends, which nothing
    else in a sweep's process imports."""
    if any(math.isnan(v) for v in values):
        return math.nan
    ordered = sorted(values)
    middle = len(ordered) // 2
    odd = len(ordered) % 2
    return float(ordered[middle] if odd else (ordered[middle - 1] + ordered[middle]) / 2)


def _largest(values: Sequence[float]) -> float:
    """NumPy's max of one or more ``values`` (NaN where one is NaN), of a few Python floats
    without making an array of them."""
    return math.nan if any(math.isnan(v) for v in values) else float(max(values))


def by_setting(sweep: Sweep, outcomes: Sequence[Outcome]) -> list[SettingRow]:
    rows: dict[tuple[Value, ...], list[Outcome]] = {}
    for variant, outcome in zip(sweep.variants, outcomes, strict=True):
        rows.setdefault(tuple(map(_cell, variant.values)), []).append(outcome)
    table = []
    for values, group in rows.items():
        ok = [o for o in group if o.status is Status.OK]
        errors = [o.final_shape_error for o in ok] or [math.nan]
        gaps = [o.min_robot_robot_m for o in ok if not math.isnan(o.min_robot_robot_m)]
        named = [(a, v) for a, v in zip(sweep.axes, values, strict=True) if len(a.values) > 1]
        shown = named or list(zip(sweep.axes, values, strict=True))  # one setting: all of it
        table.append(
            SettingRow(
                ", ".join(f"{a.key}={v}" for a, v in shown) or "as in the file",
                len(group),
                len(group) - len(ok),
                _median(errors),
                _largest(errors),
                float(min(gaps)) if gaps else math.nan,
                sum(o.collisions for o in ok),
            )
        )
    return table


def sweep_figure(sweep: Sweep, outcomes: Sequence[Outcome], path: Path) -> None:
    """Final shape error and smallest robot–robot gap per setting, every seed a dot."""
    rows = by_setting(sweep, outcomes)
    from matplotlib.figure import Figure  # only a sweep with figures pays for matplotlib

    figure = Figure(figsize=(max(6.0, 1.2 * len(rows) + 2), 6.5), layout="constrained")
    error_ax, gap_ax = figure.subplots(2, 1, sharex=True)
    per = max(len(sweep.variants) // max(len(rows), 1), 1)
    for k in range(len(rows)):
        group = [o for o in outcomes[k * per : (k + 1) * per] if o.status is Status.OK]
        x = k + (np.linspace(-0.15, 0.15, len(group)) if len(group) > 1 else np.zeros(len(group)))
        error_ax.scatter(x, [max(o.final_shape_error, 1e-12) for o in group], s=14)
        touched = [o for o in group if o.collisions]
        gap_ax.scatter(x, [o.min_robot_robot_m for o in group], s=14)
        if touched:
            gap_ax.annotate(f"{len(touched)} with contacts", (k, 0), color="crimson")
    if any(o.status is Status.OK for o in outcomes):
        error_ax.set_yscale("log")
    else:  # nothing to draw on a log scale
        error_ax.text(0.5, 0.5, "no rollout finished", ha="center", transform=error_ax.transAxes)
    error_ax.set_ylabel("final shape error [m or rad]")
    gap_ax.axhline(0.0, color="crimson", lw=0.8, label="0 m: contact")
    gap_ax.legend(loc="center right", fontsize=8)
    gap_ax.set_ylabel("smallest robot–robot gap [m]")
    gap_ax.set_xticks(range(len(rows)), [r.label for r in rows], rotation=20, ha="right")
    gap_ax.set_xlim(-0.5, len(rows) - 0.5)  # every tick inside, half a setting's room round it
    fixed = ", ".join(f"{a.key}={_cell(a.values[0])}" for a in sweep.axes if len(a.values) == 1)
    count = len(sweep.variants)
    title = f"{sweep.name}: {count} rollout{'s' if count > 1 else ''}, a dot each"
    error_ax.set_title(f"{title} ({fixed})" if fixed else title)
    figure.savefig(path, dpi=120)

"""Sweeps: many rollouts of one scenario over settings and seeds, in parallel.

A sweep is the product of ``--set KEY=V1,V2,...`` axes (``KEY`` a dotted path into the scenario
file, such as ``sensing.noise_l`` or ``followers[1].gains``; values in TOML syntax) times
``seeds`` noise seeds (``sensing.seed``, set where the scenario senses with noise). Every variant
is validated before anything runs. The rollouts run on a Dask cluster (``scheduler``, or a local
one with a worker per core); Dask reruns the tasks of a worker lost mid-sweep, and every task is
a pure function of its variant, so the results do not depend on where or how often it ran."""

import copy
import csv
import enum
import math
import os
import time
import tomllib
from collections.abc import Callable, Sequence
from concurrent.futures import ProcessPoolExecutor, as_completed
from dataclasses import astuple, dataclass, fields
from itertools import pairwise, product
from pathlib import Path
from typing import Any

import numpy as np
from formation.planner import PlanError
from formation.scenarios.errors import ScenarioError
from formation.scenarios.pipeline import run
from formation.scenarios.schema import parse_scenario
from matplotlib.figure import Figure

Value = float | int | bool | str | list[Any]
MAX_VARIANTS = 100_000
SCHEDULER_TIMEOUT_S = 5.0


@dataclass(frozen=True)
class Axis:
    """One ``--set``: a dotted key of the scenario file and the values it takes."""

    key: str
    values: tuple[Value, ...]


@dataclass(frozen=True)
class Variant:
    """One rollout of a sweep: a value per axis (in axis order) and a seed."""

    values: tuple[Value, ...]
    seed: int


class Status(enum.Enum):
    """How one rollout of a sweep ended."""

    OK = "ok"
    NO_PLAN = "no plan"
    DIVERGED = "diverged"
    FAILED = "failed"


@dataclass(frozen=True)
class Outcome:
    """What one rollout gave: its ``status`` and, unless ok, the ``error`` in words; the final
    shape error, the smallest robot–robot and robot–obstacle gaps (m, NaN where there are none
    or the run failed), the contacts, switches and the longest time a robot spent saturated
    (s)."""

    status: Status
    error: str | None
    final_shape_error: float
    min_robot_robot_m: float
    min_robot_obstacle_m: float
    collisions: int
    switches: int
    saturated_s: float
    wall_time_s: float

    @classmethod
    def failed(cls, status: Status, error: str) -> "Outcome":
        nan = math.nan
        return cls(status, error, nan, nan, nan, 0, 0, nan, 0.0)


def _split_values(text: str) -> list[str]:
    """Split on the commas outside brackets and quotes."""
    parts, depth, quote, start = [], 0, "", 0
    for i, c in enumerate(text):
        if quote:
            quote = "" if c == quote else quote
        elif c in "\"'":
            quote = c
        elif c == "[":
            depth += 1
        elif c == "]":
            depth -= 1
        elif c == "," and depth == 0:
            parts.append(text[start:i])
            start = i + 1
    parts.append(text[start:])
    return [p.strip() for p in parts]


def parse_axis(text: str) -> Axis:
    """``KEY=V1,V2,...`` as an :class:`Axis`; raises ScenarioError for ``--set``."""
    key, sep, values = text.partition("=")
    key = key.strip()
    if not sep or not key or not values.strip():
        raise ScenarioError("--set", key, f"expected KEY=V1,V2,... (got {text!r})")
    parsed = []
    for item in _split_values(values):
        try:
            parsed.append(tomllib.loads(f"v = {item}")["v"])
        except tomllib.TOMLDecodeError:
            raise ScenarioError("--set", key, f"not a TOML value: {item!r}") from None
    return Axis(key, tuple(parsed))


def _steps(key: str) -> list[str | int]:
    steps: list[str | int] = []
    for part in key.split("."):
        name, _, rest = part.partition("[")
        if not name:
            raise ScenarioError("--set", key, "empty name in the key")
        steps.append(name)
        while rest:
            index, _, rest = rest.partition("]")
            if not index.isdigit():
                raise ScenarioError("--set", key, f"bad index [{index}]")
            steps.append(int(index))
            rest = rest.removeprefix("[")
    return steps


def apply(data: dict[str, Any], key: str, value: Value) -> None:
    """Set ``key`` (a dotted path, ``name[i]`` indexing arrays of tables) in ``data``, creating
    a missing last table."""
    steps = _steps(key)
    target: Any = data
    for step, following in pairwise(steps):
        if isinstance(step, int):
            if not isinstance(target, list) or step >= len(target):
                raise ScenarioError("--set", key, f"no item [{step}] in the scenario")
            target = target[step]
        else:
            if not isinstance(target, dict):
                raise ScenarioError("--set", key, f"{step!r} is not inside a table")
            if step not in target:
                if isinstance(following, int):
                    raise ScenarioError("--set", key, f"no array {step!r} in the scenario")
                target[step] = {}
            target = target[step]
    last = steps[-1]
    if isinstance(last, int) or not isinstance(target, dict):
        raise ScenarioError("--set", key, "must name a value inside a table")
    target[last] = value


def variant_data(base: dict[str, Any], axes: Sequence[Axis], variant: Variant) -> dict[str, Any]:
    """The scenario data of ``variant``: the axes' values set, and the seed where it senses."""
    data = copy.deepcopy(base)
    for axis, value in zip(axes, variant.values, strict=True):
        apply(data, axis.key, value)
    sensing = data.get("sensing")
    if isinstance(sensing, dict):
        sensing["seed"] = variant.seed
    return data


def run_variant(
    base: dict[str, Any], source: str, axes: Sequence[Axis], variant: Variant
) -> Outcome:
    """Roll one variant out (a pure function of its arguments: safe to rerun anywhere). Any
    failure is the variant's outcome, never the sweep's end."""
    start = time.perf_counter()
    try:
        scenario = parse_scenario(variant_data(base, axes, variant), source)
        summary = run(scenario).summary
    except PlanError as e:
        return Outcome.failed(Status.NO_PLAN, f"no plan: {e.status}")
    except Exception as e:
        return Outcome.failed(Status.FAILED, f"{type(e).__name__}: {e}".splitlines()[0])
    gaps = summary.min_clearance
    diverged = summary.diverged
    return Outcome(
        Status.OK if diverged is None else Status.DIVERGED,
        None
        if diverged is None
        else f"{diverged.robot} at t = {diverged.t:g} s: {diverged.reason}",
        summary.final_shape_error,
        math.nan if gaps.robot_robot is None else gaps.robot_robot,
        math.nan if gaps.robot_obstacle is None else gaps.robot_obstacle,
        summary.collisions,
        len(summary.switches),
        max(summary.saturated_s.values(), default=0.0),
        time.perf_counter() - start,
    )


@dataclass(frozen=True)
class Sweep:
    """A validated sweep of ``source``: its axes, seeds and variants (axis values vary slowest,
    then seeds)."""

    base: dict[str, Any]
    source: str
    name: str
    axes: tuple[Axis, ...]
    variants: tuple[Variant, ...]
    noisy: bool
    """Whether the scenario senses with noise, so that its seeds matter."""


def plan_sweep(base: dict[str, Any], source: str, axes: Sequence[Axis], seeds: int) -> Sweep:
    """Every variant of the sweep, each validated (ScenarioError names the ``--set`` value)."""
    if seeds < 1:
        raise ScenarioError("--seeds", "", f"must be at least 1 (got {seeds})")
    count = math.prod(len(axis.values) for axis in axes) * seeds
    if count > MAX_VARIANTS:
        raise ScenarioError("--set", "", f"{count} rollouts is more than {MAX_VARIANTS}")
    grid = product(*(axis.values for axis in axes))
    variants = tuple(Variant(tuple(values), s) for values in grid for s in range(seeds))
    name, noisy = "sweep", False
    for variant in variants[::seeds]:
        label = ", ".join(f"{a.key}={v}" for a, v in zip(axes, variant.values, strict=True))
        try:
            scenario = parse_scenario(variant_data(base, axes, variant), source)
        except ScenarioError as e:
            raise ScenarioError(f"{source} with {label}", e.key, e.message) from None
        name, noisy = scenario.name, noisy or scenario.sensing is not None
    return Sweep(base, source, name, tuple(axes), variants, noisy)


Progress = Callable[[int, int], None]


def _local_workers() -> int:
    return max(len(os.sched_getaffinity(0)) if hasattr(os, "sched_getaffinity") else 1, 1)


def execute(
    sweep: Sweep,
    scheduler: str | None = None,
    workers: int | None = None,
    progress: Progress | None = None,
    task: Callable[..., Outcome] = run_variant,
) -> list[Outcome]:
    """Run every variant, in parallel; outcomes in variant order. On Dask (``scheduler`` an
    address, else a local cluster) where ``dask.distributed`` is installed, else on local
    processes."""
    report = progress or (lambda done, total: None)
    total = len(sweep.variants)
    args = [(sweep.base, sweep.source, sweep.axes, v) for v in sweep.variants]
    outcomes: list[Outcome | None] = [None] * total
    try:
        from distributed import Client, LocalCluster
        from distributed import as_completed as dask_completed
    except ImportError:
        if scheduler is not None:
            raise ScenarioError(
                "--scheduler", "", "needs dask: pip install 'formation[sweep]'"
            ) from None
        with ProcessPoolExecutor(workers or _local_workers()) as pool:
            pending = {pool.submit(task, *a): i for i, a in enumerate(args)}
            for done, future in enumerate(as_completed(pending), 1):
                outcomes[pending[future]] = future.result()
                report(done, total)
        return [o for o in outcomes if o is not None]
    cluster = None
    if scheduler is None:
        cluster = LocalCluster(
            n_workers=workers or _local_workers(),
            threads_per_worker=1,
            processes=True,
            dashboard_address=None,
        )
    try:
        client = Client(cluster) if cluster is not None else _client(str(scheduler))
        with client:
            futures = [client.submit(task, *a, pure=False) for a in args]
            index = {f.key: i for i, f in enumerate(futures)}
            for done, future in enumerate(dask_completed(futures), 1):
                outcomes[index[future.key]] = future.result()
                report(done, total)
    finally:
        if cluster is not None:
            cluster.close()
    return [o for o in outcomes if o is not None]


def _client(address: str) -> Any:
    """A client of the scheduler at ``address``, or ScenarioError within a few seconds."""
    from distributed import Client

    try:
        return Client(address, timeout=f"{SCHEDULER_TIMEOUT_S:g}s")
    except (OSError, TimeoutError, ValueError, TypeError) as e:
        what = f"{type(e).__name__}: {e}".splitlines()[0]
        raise ScenarioError("--scheduler", "", f"cannot reach {address!r} ({what})") from None


def outcome_fields() -> list[str]:
    return [f.name for f in fields(Outcome)]


def write_csv(path: Path, sweep: Sweep, outcomes: Sequence[Outcome]) -> None:
    with path.open("w", newline="", encoding="utf-8") as handle:
        writer = csv.writer(handle)
        writer.writerow([*(a.key for a in sweep.axes), "seed", *outcome_fields()])
        for variant, outcome in zip(sweep.variants, outcomes, strict=True):
            cells = [outcome.status.value, outcome.error or "", *astuple(outcome)[2:]]
            writer.writerow([*map(_cell, variant.values), variant.seed, *cells])


def _cell(value: Value) -> str:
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


def by_setting(sweep: Sweep, outcomes: Sequence[Outcome]) -> list[SettingRow]:
    rows: dict[tuple[Value, ...], list[Outcome]] = {}
    for variant, outcome in zip(sweep.variants, outcomes, strict=True):
        rows.setdefault(tuple(map(_cell, variant.values)), []).append(outcome)
    table = []
    for values, group in rows.items():
        ok = [o for o in group if o.status is Status.OK]
        errors = np.array([o.final_shape_error for o in ok]) if ok else np.array([np.nan])
        gaps = np.array([o.min_robot_robot_m for o in ok]) if ok else np.array([np.nan])
        label = ", ".join(
            f"{a.key}={v}" for a, v in zip(sweep.axes, values, strict=True) if len(a.values) > 1
        )
        table.append(
            SettingRow(
                label or "as set",
                len(group),
                len(group) - len(ok),
                float(np.median(errors)),
                float(np.max(errors)),
                float(np.nanmin(gaps)) if not np.all(np.isnan(gaps)) else math.nan,
                sum(o.collisions for o in ok),
            )
        )
    return table


def sweep_figure(sweep: Sweep, outcomes: Sequence[Outcome], path: Path) -> None:
    """Final shape error and smallest robot–robot gap per setting, every seed a dot."""
    rows = by_setting(sweep, outcomes)
    figure = Figure(figsize=(max(6.0, 1.2 * len(rows) + 2), 6.5), layout="constrained")
    error_ax, gap_ax = figure.subplots(2, 1, sharex=True)
    per = max(len(sweep.variants) // max(len(rows), 1), 1)
    for k in range(len(rows)):
        group = [o for o in outcomes[k * per : (k + 1) * per] if o.status is Status.OK]
        x = np.full(len(group), k) + np.linspace(-0.15, 0.15, len(group))
        error_ax.scatter(x, [max(o.final_shape_error, 1e-12) for o in group], s=14)
        touched = [o for o in group if o.collisions]
        gap_ax.scatter(x, [o.min_robot_robot_m for o in group], s=14)
        if touched:
            gap_ax.annotate(f"{len(touched)} with contacts", (k, 0), color="crimson")
    error_ax.set_yscale("log")
    error_ax.set_ylabel("final shape error")
    gap_ax.axhline(0.0, color="crimson", lw=0.8)
    gap_ax.set_ylabel("smallest robot–robot gap (m)")
    gap_ax.set_xticks(range(len(rows)), [r.label for r in rows], rotation=20, ha="right")
    fixed = ", ".join(f"{a.key}={_cell(a.values[0])}" for a in sweep.axes if len(a.values) == 1)
    title = f"{sweep.name}: {len(sweep.variants)} rollouts"
    error_ax.set_title(f"{title} ({fixed})" if fixed else title)
    figure.savefig(path, dpi=120)

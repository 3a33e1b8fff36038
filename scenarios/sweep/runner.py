"""Running a sweep's variants in parallel, in batches: on local processes forked from this one
(:mod:`.pool`: they start with the engine loaded), or on the Dask cluster of a scheduler's
address; every failure is the variant's own outcome."""

import functools
import importlib
import math
import os
import struct
import sys
import threading
import time
from collections.abc import Callable, Sequence
from typing import TYPE_CHECKING, Any

from formation.control.engine.compiler import CompilerError, usable_cache
from formation.control.engine.simulator import compiled_engine, kernel_set
from formation.planner.problem import PlanningProblem
from formation.scenarios.jobs.pipeline import PlanOutcome, as_driven, plan_leader, run
from formation.scenarios.spec.errors import ScenarioError
from formation.scenarios.spec.limits import USABLE_FRACTION, estimate_bytes
from formation.scenarios.spec.scenario import Scenario
from formation.scenarios.spec.schema import parse_scenario
from formation.scenarios.sweep.batched import (
    Driven,
    Group,
    batchable,
    driven,
    group_of,
    run_group,
)
from formation.scenarios.sweep.grammar import Axis
from formation.scenarios.sweep.outcome import Found, Outcome, Status, outcome_of
from formation.scenarios.sweep.pool import MEMORY_ENVIRONMENT, Died, Raised, run_batches
from formation.scenarios.sweep.variants import Sweep, Variant, variant_data, variant_scenario

if TYPE_CHECKING:  # a sweep of a given motion imports none of the planner's solving modules
    from formation.planner.solve import PlanError

SCHEDULER_TIMEOUT_S = 5.0


def run_variant(
    base: dict[str, Any], source: str, axes: Sequence[Axis], variant: Variant
) -> Outcome:
    """Roll one variant out (a pure function of its arguments: safe to rerun anywhere). Any
    failure is the variant's outcome, never the sweep's end."""
    start = time.perf_counter()
    try:
        scenario = parse_scenario(variant_data(base, axes, variant), source)
    except Exception as e:
        return Outcome.failed(Status.FAILED, f"{type(e).__name__}: {e}".splitlines()[0])
    return run_scenario(scenario, start)


Plans = dict[PlanningProblem, "PlanOutcome | PlanError"]
"""Leader plans by planning problem (a plan without replanning is a function of it alone)."""


def _plan(scenario: Scenario, plans: Plans) -> PlanOutcome | None:
    """The plan of ``scenario``'s problem from ``plans``, made there if it is not yet; None
    where the leader is not planned, or replans (its plans follow the rollout)."""
    if scenario.planning is None or scenario.replanning is not None:
        return None
    from formation.planner.solve import PlanError

    if scenario.planning not in plans:
        try:
            plans[scenario.planning] = plan_leader(scenario)
        except PlanError as e:
            plans[scenario.planning] = e
    found = plans[scenario.planning]
    if isinstance(found, PlanError):
        raise found
    return found


def run_scenario(
    scenario: Scenario, start: float | None = None, plans: Plans | None = None
) -> Outcome:
    """Roll a variant's parsed ``scenario`` out (as :func:`run_variant`); its wall time from
    ``start`` (default: now); its leader's plan from ``plans`` where one of its problem is
    there (else made and put there)."""
    start = time.perf_counter() if start is None else start
    try:
        too_big = _beyond_worker_memory(scenario)
        if too_big is not None:
            return Outcome.failed(Status.FAILED, too_big)
        planned = None if plans is None else _plan(scenario, plans)
        result = run(scenario) if planned is None else run(scenario, leader_plan=planned)
    except Exception as e:
        from formation.planner.solve import PlanError  # not before: a given motion plans nothing

        if isinstance(e, PlanError):
            return Outcome.failed(Status.NO_PLAN, f"no plan: {e.status}")
        return Outcome.failed(Status.FAILED, f"{type(e).__name__}: {e}".splitlines()[0])
    summary = result.summary
    found = Found(
        summary.final_shape_error,
        summary.min_clearance,
        summary.collisions,
        len(summary.switches),
        max((m.saturated_s for m in summary.motion.values()), default=0.0),
    )
    return outcome_of(result.trajectory, found, scenario.dt, time.perf_counter() - start)


def run_scenarios(scenarios: Sequence[Scenario]) -> list[Outcome]:
    """:func:`run_scenario` of each, in one worker: the leader planned once for all of one
    planning problem, and the variants of one structure (:func:`~.batched.group_of`) rolled
    out as one batch of the engine, each with the outcome its separate run gives (where a
    batch fails, each of its variants runs alone, to fail on its own)."""
    plans: Plans = {}
    outcomes: list[Outcome | None] = [None] * len(scenarios)
    groups: list[Group] = []
    for i, scenario in enumerate(scenarios):
        motion = _batch_motion(scenario, plans)
        group = None if motion is None else _grouped(groups, scenario, motion)
        if group is None:
            outcomes[i] = run_scenario(scenario, plans=plans)
        else:
            group.indices.append(i)
    for group in groups:
        try:
            results = run_group(group, [scenarios[i] for i in group.indices])
        except Exception:
            results = [run_scenario(scenarios[i], plans=plans) for i in group.indices]
        for i, outcome in zip(group.indices, results, strict=True):
            outcomes[i] = outcome
    return [o for o in outcomes if o is not None]


def _grouped(groups: list[Group], scenario: Scenario, motion: Driven) -> Group | None:
    """``scenario``'s group among ``groups`` (see :func:`~.batched.group_of`); None where its
    data or settings cannot be built or compared (its own run says why)."""
    try:
        return group_of(groups, scenario, motion)
    except Exception:  # never a batch's failure: the variant's own run fails, or not
        return None


def _batch_motion(scenario: Scenario, plans: Plans) -> Driven | None:
    """The motion ``scenario``'s lead robot drives in a batch, driven as its separate run
    drives it (so variants of other rates, limits or steps fall in other groups); None where
    it runs alone (it is not :func:`~.batched.batchable`, fits no worker's memory, has no
    plan, or its motion cannot be driven: its own run says why)."""
    if not batchable(scenario) or _beyond_worker_memory(scenario) is not None:
        return None
    try:
        planned = _plan(scenario, plans)
        # As its own run drives it: tracked at its rate, limits, step and length.
        motion = scenario.motion if planned is None else as_driven(scenario, planned).motion
        return None if motion is None else driven(scenario, motion)
    except Exception:  # its own run fails, or succeeds, on its own
        return None


def run_parsed(sweep: Sweep, first: int, stop: int) -> list[Outcome]:
    """Variants ``first`` to ``stop`` of ``sweep`` from the scenarios it parsed (a worker
    forked from the sweep's process has them already: only the two numbers are sent)."""
    return run_scenarios([variant_scenario(sweep, i) for i in range(first, stop)])


def worker_memory() -> int | None:
    """The memory (bytes) the worker running this has to itself (a local worker has the
    machine's total over their number); None outside a worker."""
    share = os.environ.get(MEMORY_ENVIRONMENT, "")
    if share.isdigit():
        return int(share)
    if "distributed" not in sys.modules:  # a Dask worker has imported it; 0.8 s of CPU if not
        return None
    try:
        from distributed import get_worker

        limit = get_worker().memory_manager.memory_limit
    except (ImportError, ValueError, AttributeError):
        return None
    return int(limit) if limit else None


def _beyond_worker_memory(scenario: Scenario) -> str | None:
    """Why ``scenario`` cannot run in this worker's share of memory (the check before the run
    measured the whole machine's), or None."""
    share = worker_memory()
    robots, obstacles = len(scenario.formation.names), len(scenario.obstacles) + len(scenario.walls)
    need = estimate_bytes(robots, scenario.steps, obstacles)
    if share is None or need <= USABLE_FRACTION * share:
        return None
    return (
        f"needs about {need / 2**30:.1f} GiB; a worker has {share / 2**30:.1f} GiB "
        "(fewer --workers give each more)"
    )


Progress = Callable[[int, int], None]
Task = Callable[[dict[str, Any], str, Sequence[Axis], Variant], Outcome]
BATCHES_PER_WORKER = 4
"""Variants go to the workers in batches, about this many per worker: a task's cost is its
rollouts, not its scheduling, while a slow batch still leaves others to balance the load."""


def run_variants(
    task: Task,
    base: dict[str, Any],
    source: str,
    axes: Sequence[Axis],
    variants: Sequence[Variant],
) -> list[Outcome]:
    """``task`` of each variant in turn, in one worker: one compiled engine and one set of
    kernels serve them all (nothing is compiled per variant)."""
    return [task(base, source, axes, v) for v in variants]


def batch_size(total: int, workers: int) -> int:
    """Variants per task for ``total`` variants on ``workers`` workers."""
    return max(1, math.ceil(total / (max(workers, 1) * BATCHES_PER_WORKER)))


def _local_workers() -> int:
    return max(len(os.sched_getaffinity(0)) if hasattr(os, "sched_getaffinity") else 1, 1)


ROLLOUT_IMPORTS = ("numpy.random",)
"""What a rollout imports on its first call: numpy's generators (the sensing noise)."""


def _load_engine() -> None:
    """Load the compiled engine (building it if the cache has none) and import what a rollout
    imports in this process, once, before the workers are forked from it; without a
    compiler, build the VM's kernels."""
    for name in ROLLOUT_IMPORTS:
        importlib.import_module(name)
    try:
        compiled_engine(usable_cache())
    except CompilerError:
        kernel_set()


def _machine_memory() -> int:
    return os.sysconf("SC_PAGE_SIZE") * os.sysconf("SC_PHYS_PAGES")


def execute(
    sweep: Sweep,
    scheduler: str | None = None,
    workers: int | None = None,
    progress: Progress | None = None,
    task: Task | None = None,
    batch: int | None = None,
) -> list[Outcome]:
    """Run every variant, in parallel, ``batch`` variants a task (default
    :func:`batch_size`); outcomes in variant order. On ``workers`` local processes (default:
    one per core), or on the Dask cluster at ``scheduler``. Each variant runs from the
    scenario the sweep parsed, or through ``task`` where it is given."""
    report = progress or (lambda done, total: None)
    total = len(sweep.variants)
    size = batch or batch_size(total, workers or _local_workers())
    starts = range(0, total, size)
    ranges = [(i, min(i + size, total)) for i in starts]
    counts = [stop - first for first, stop in ranges]
    parsed = task is None and len(sweep.scenarios) > 0
    function: Callable[..., list[Outcome]] = run_variants
    args: list[tuple[Any, ...]] = [
        (task or run_variant, sweep.base, sweep.source, sweep.axes, sweep.variants[i : i + size])
        for i in starts
    ]
    outcomes: list[Outcome | None] = [None] * total
    done = 0

    def finish(i: int, results: list[Outcome]) -> None:
        nonlocal done
        outcomes[starts[i] : starts[i] + len(results)] = results
        done += len(results)
        report(done, total)

    if scheduler is None:
        count = max(1, workers or _local_workers())
        _load_engine()
        report(0, total)  # the workers are starting
        if parsed:
            function = functools.partial(run_parsed, sweep)
            args = ranges
        run_batches(
            function,
            args,
            count,
            lambda i, result: finish(i, _batch_results(result, counts[i])),
            memory=_machine_memory() // count,
        )
        return [o for o in outcomes if o is not None]
    try:
        from distributed import as_completed as dask_completed
    except ImportError:
        needs = "needs dask: pip install 'formation[sweep]'"
        raise ScenarioError("--scheduler", "", needs) from None
    with _client(str(scheduler)) as client:
        report(0, total)  # connected
        if parsed:
            function = run_scenarios
            args = [
                ([variant_scenario(sweep, j) for j in range(i, i + n)],)
                for i, n in zip(starts, counts, strict=True)
            ]
        futures = [client.submit(function, *a, pure=False) for a in args]
        index = {f.key: i for i, f in enumerate(futures)}
        for future in dask_completed(futures):
            i = index[future.key]
            finish(i, _results(future, counts[i]))
    return [o for o in outcomes if o is not None]


def _batch_results(result: Any, count: int) -> list[Outcome]:
    """A local batch's outcomes; each a failure if its worker died on it every time it ran,
    or if its task raised."""
    if isinstance(result, Died):
        why = f"its worker died ({result.deaths} times; out of memory?)"
        return [Outcome.failed(Status.FAILED, why) for _ in range(count)]
    if isinstance(result, Raised):
        return [Outcome.failed(Status.FAILED, result.error) for _ in range(count)]
    outcomes: list[Outcome] = result
    return outcomes


def _results(future: Any, count: int) -> list[Outcome]:
    """A batch's outcomes; each a failure if its worker died on it (Dask gave up on it after
    its retries, or the process pool broke), so one variant cannot sink the sweep."""
    try:
        results: list[Outcome] = future.result()
    except (KeyboardInterrupt, ScenarioError):
        raise
    except Exception as e:
        why = f"its worker died ({type(e).__name__}; out of memory?)"
        return [Outcome.failed(Status.FAILED, why) for _ in range(count)]
    return results


def _client(address: str) -> Any:
    """A client of the scheduler at ``address``, or ScenarioError within a few seconds: also
    for a listener that never answers (Dask's own timeout waits on its handshake for ever) and
    one that answers garbage (read as a message of gigabytes, or frames its header cannot
    hold: a struct.error)."""
    from distributed import Client

    found: dict[str, Any] = {}

    def connect() -> None:
        try:
            found["client"] = Client(address, timeout=f"{SCHEDULER_TIMEOUT_S:g}s")
        except BaseException as e:  # handed to the caller's thread
            found["error"] = e

    thread = threading.Thread(target=connect, name="formation-connect", daemon=True)
    thread.start()
    thread.join(SCHEDULER_TIMEOUT_S)
    if thread.is_alive():
        silent = f"no answer in {SCHEDULER_TIMEOUT_S:g} s"
        raise ScenarioError("--scheduler", "", f"cannot reach {address!r} ({silent})")
    error = found.get("error")
    if isinstance(
        error, OSError | TimeoutError | ValueError | TypeError | MemoryError | struct.error
    ):
        what = f"{type(error).__name__}: {error}".splitlines()[0][:120]
        raise ScenarioError("--scheduler", "", f"cannot reach {address!r} ({what})") from None
    if error is not None:
        raise error
    return found["client"]

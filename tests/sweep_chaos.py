"""A sweep task that takes its worker down the first time it runs (for the lost-worker test).
Imported by the Dask workers, so it lives beside the tests on their PYTHONPATH."""

import os
from pathlib import Path

from formation.scenarios.sweep import run_variant


def crash_once(marker: str, *args: object) -> object:
    path = Path(marker)
    if not path.exists():
        path.write_text("crashed")
        os._exit(1)
    return run_variant(*args)  # type: ignore[arg-type]


def crash_always(marker: str, *args: object) -> object:
    """Takes its worker down every time it runs the variant whose first value is 0.02 (the
    ``marker`` counts the crashes)."""
    variant = args[-1]
    if variant.values[0] == 0.02:  # type: ignore[attr-defined]
        with Path(marker).open("a") as tally:
            tally.write("x")
        os._exit(1)
    return run_variant(*args)  # type: ignore[arg-type]


def engine_loaded_before(*args: object) -> object:
    """The variant's outcome, its error saying whether this worker had the compiled engine
    loaded, formation's run imported and what a rollout imports, before its first variant (a
    worker forked from the sweep's process inherits them)."""
    import dataclasses
    import sys

    from formation.control.engine.simulator import compiled_engine
    from formation.scenarios.sweep.runner import ROLLOUT_IMPORTS

    loaded = compiled_engine.cache_info().currsize >= 1
    imported = "formation.scenarios.jobs.pipeline" in sys.modules
    rollout = all(name in sys.modules for name in ROLLOUT_IMPORTS)
    outcome = run_variant(*args)  # type: ignore[arg-type]
    return dataclasses.replace(outcome, error=f"{loaded} {imported} {rollout}")


def probe(n: int) -> int:
    """Batch 1 takes its worker down every time; batch 2 raises; the rest give 10 n."""
    if n == 1:
        os._exit(1)
    if n == 2:
        raise ValueError("two")
    return 10 * n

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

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

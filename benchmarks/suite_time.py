"""How long the test suite takes: the README's test command, ``python -m pytest``, run once from
the checkout's root with an empty pytest cache (so with the compile cache a fresh checkout
has: every rollout compiled anew), timed on the wall and in CPU. Prints JSON; ``--out FILE``
also writes it (``benchmarks/results/suite.json``, quoted by the README's *Measured*). A
failing suite is not a measurement: it exits 1 and writes nothing.

Run it on a quiet machine (the load average when it starts and ends is recorded beside the
times)::

    python benchmarks/suite_time.py --out benchmarks/results/suite.json
    python docs/measured.py --write
"""

import argparse
import os
import re
import resource
import subprocess
import sys
import tempfile
import time
from pathlib import Path
from typing import Any

from results_file import report

ROOT = Path(__file__).resolve().parent.parent
COMMAND = ("python", "-m", "pytest")
"""The README's test command."""


def _counts(output: str) -> dict[str, int]:
    """``{"passed": 900, "skipped": 2, ...}`` from pytest's last line."""
    lines = [line for line in output.splitlines() if line.strip()]
    last = lines[-1] if lines else ""
    return {what: int(n) for n, what in re.findall(r"(\d+) (\w+)", last)}


def measure() -> tuple[dict[str, Any], int]:
    """The suite's times and counts, and pytest's exit code."""
    before = resource.getrusage(resource.RUSAGE_CHILDREN)
    load_before = os.getloadavg()[0]
    with tempfile.TemporaryDirectory() as cache:
        start = time.perf_counter()
        done = subprocess.run(
            [sys.executable, *COMMAND[1:], "-q", "-o", f"cache_dir={cache}"],
            cwd=ROOT,
            capture_output=True,
            text=True,
            check=False,
        )
        wall = time.perf_counter() - start
    after = resource.getrusage(resource.RUSAGE_CHILDREN)
    cpu = (after.ru_utime - before.ru_utime) + (after.ru_stime - before.ru_stime)
    result = {
        "command": " ".join(COMMAND),
        "wall_s": wall,
        "cpu_s": cpu,
        "cores": os.cpu_count(),
        "load_average_start": load_before,
        "load_average_end": os.getloadavg()[0],
        "tests": _counts(done.stdout),
    }
    if done.returncode != 0:
        failed = [line for line in done.stdout.splitlines() if line.startswith("FAILED")]
        print("\n".join(failed or done.stdout.splitlines()[-20:]), file=sys.stderr)
    return result, done.returncode


def main() -> None:
    parser = argparse.ArgumentParser(description=__doc__)
    parser.add_argument("--out", type=Path, help="also write the JSON here")
    args = parser.parse_args()
    result, code = measure()
    if code != 0:
        print(f"the suite failed (pytest exit {code}): {result['tests']}", file=sys.stderr)
        sys.exit(1)
    report(result, args.out)


if __name__ == "__main__":
    main()

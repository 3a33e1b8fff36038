"""What one ``formation run lines_and_arcs --no-plots`` costs from the shell: the CPU time
(user + system) of the whole process, from the interpreter's start to its exit, the median of
``--repeats`` runs after one that fills the compile cache and the bytecode caches (the state a
user's second run is in; ``PYTHONDONTWRITEBYTECODE`` is dropped for it), and the share of
CPU time the heavy imports take in one more run (``-X importtime``). Prints JSON; ``--out FILE``
also writes it (``benchmarks/results/startup.json``)."""

import argparse
import os
import re
import resource
import statistics
import subprocess
import sys
import tempfile
import time
from pathlib import Path
from typing import Any

from results_file import report

COMMAND = ("-m", "formation", "run", "lines_and_arcs", "--no-plots", "--out")
HEAVY = ("casadi", "numpy", "networkx", "matplotlib", "fcl", "distributed", "dask", "scipy")
TARGET_CPU_S = 0.5


def _environment() -> dict[str, str]:
    env = {k: v for k, v in os.environ.items() if k != "PYTHONDONTWRITEBYTECODE"}
    return {**env, "MPLBACKEND": "Agg"}


def one_run(folder: Path, out: str, extra: tuple[str, ...] = ()) -> tuple[float, float, str]:
    """One run's CPU seconds (user + system, its children's included), wall seconds and
    standard error."""
    before = resource.getrusage(resource.RUSAGE_CHILDREN)
    start = time.perf_counter()
    done = subprocess.run(
        [sys.executable, *extra, *COMMAND, out],
        cwd=folder,
        env=_environment(),
        capture_output=True,
        text=True,
        check=True,
    )
    wall = time.perf_counter() - start
    after = resource.getrusage(resource.RUSAGE_CHILDREN)
    cpu = (after.ru_utime - before.ru_utime) + (after.ru_stime - before.ru_stime)
    return cpu, wall, done.stderr


def imported(stderr: str) -> dict[str, float]:
    """Seconds (cumulative, as ``-X importtime`` reports them) of each heavy package that
    was imported."""
    found: dict[str, float] = {}
    for line in stderr.splitlines():
        match = re.match(r"import time:\s+\d+ \|\s+(\d+) \|\s*(\S+)$", line)
        if match is not None and match.group(2) in HEAVY:
            found[match.group(2)] = int(match.group(1)) / 1e6
    return found


def main() -> None:
    parser = argparse.ArgumentParser(description=__doc__)
    parser.add_argument("--repeats", type=int, default=7)
    parser.add_argument("--out", type=Path, help="also write the JSON here")
    args = parser.parse_args()
    with tempfile.TemporaryDirectory() as name:
        folder = Path(name)
        one_run(folder, "warm")
        runs = [one_run(folder, f"run{i}") for i in range(args.repeats)]
        *_, stderr = one_run(folder, "imports", ("-X", "importtime"))
    cpu = [c for c, _, _ in runs]
    result: dict[str, Any] = {
        "command": "formation run lines_and_arcs --no-plots",
        "repeats": args.repeats,
        "cpu_s": cpu,
        "median_cpu_s": statistics.median(cpu),
        "median_wall_s": statistics.median(w for _, w, _ in runs),
        "target_cpu_s": TARGET_CPU_S,
        "imports_wall_s": imported(stderr),
    }
    report(result, args.out)


if __name__ == "__main__":
    main()

"""A 64-variant ``formation sweep`` against one ``formation run`` of the same scenario, from the
shell: lines_and_arcs over four distances of each of two followers, two sensing noises and two
seeds, on ``--workers`` local workers, without figures. The two commands alternate
``--repeats`` times (after one of each that fills the compile and bytecode caches); each one's
wall time and CPU time (user + system, its workers' included) are measured, and the ratio of
the medians is the sweep's cost in runs (and the medians' difference in CPU over the variants,
what each costs beyond a run's start-up). The machine's one-minute load average is kept too
(its median over the repeats): the wall times are the share of the cores the commands got, and
at a load above the cores the wall ratio nears the CPU one. Prints JSON; ``--out FILE`` also
writes it (``benchmarks/results/sweep.json``)."""

import argparse
import os
import resource
import statistics
import subprocess
import sys
import tempfile
import time
from pathlib import Path
from typing import Any

from results_file import report

SETS = (
    "followers[0].l=0.8,1.0,1.2,1.4",
    "followers[1].l=0.8,1.0,1.2,1.4",
    "sensing.noise_l=0,0.01",
)
SEEDS = 2
TARGET_RATIO = 1.5


def _timed(argv: list[str], folder: Path) -> tuple[float, float]:
    """Wall and CPU seconds of one command (its children's CPU included)."""
    env = {k: v for k, v in os.environ.items() if k != "PYTHONDONTWRITEBYTECODE"}
    before = resource.getrusage(resource.RUSAGE_CHILDREN)
    start = time.perf_counter()
    subprocess.run(
        [sys.executable, "-m", "formation", *argv],
        cwd=folder,
        env={**env, "MPLBACKEND": "Agg"},
        capture_output=True,
        check=True,
    )
    wall = time.perf_counter() - start
    after = resource.getrusage(resource.RUSAGE_CHILDREN)
    return wall, (after.ru_utime - before.ru_utime) + (after.ru_stime - before.ru_stime)


def main() -> None:
    parser = argparse.ArgumentParser(description=__doc__)
    parser.add_argument("--workers", type=int, default=2)
    parser.add_argument("--repeats", type=int, default=5)
    parser.add_argument("--out", type=Path, help="also write the JSON here")
    args = parser.parse_args()
    axes = [word for axis in SETS for word in ("--set", axis)]
    sweep = ["sweep", "lines_and_arcs", *axes, "--seeds", str(SEEDS), "--no-plots", "--force"]
    sweep += ["--workers", str(args.workers), "--out", "sweep"]
    one = ["run", "lines_and_arcs", "--no-plots", "--force", "--out", "run"]
    runs: list[tuple[float, float]] = []
    sweeps: list[tuple[float, float]] = []
    loads = [os.getloadavg()[0]]
    with tempfile.TemporaryDirectory() as name:
        folder = Path(name)
        _timed(one, folder)
        _timed(sweep, folder)
        for _ in range(args.repeats):
            runs.append(_timed(one, folder))
            sweeps.append(_timed(sweep, folder))
            loads.append(os.getloadavg()[0])
    variants = 4 * 4 * 2 * SEEDS
    wall = statistics.median(w for w, _ in sweeps), statistics.median(w for w, _ in runs)
    cpu = statistics.median(c for _, c in sweeps), statistics.median(c for _, c in runs)
    result: dict[str, Any] = {
        "variants": variants,
        "workers": args.workers,
        "repeats": args.repeats,
        "sweep_wall_s": [w for w, _ in sweeps],
        "sweep_cpu_s": [c for _, c in sweeps],
        "run_wall_s": [w for w, _ in runs],
        "run_cpu_s": [c for _, c in runs],
        "sweep_over_run_wall": wall[0] / wall[1],
        "sweep_over_run_cpu": cpu[0] / cpu[1],
        "extra_cpu_per_variant_s": (cpu[0] - cpu[1]) / variants,
        "target_wall_ratio": TARGET_RATIO,
        "load_average": statistics.median(loads),
    }
    report(result, args.out)


if __name__ == "__main__":
    main()

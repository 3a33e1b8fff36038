"""Rendering the default scenario's animation: seconds and peak memory, against the targets
of 8 s and 250 MB. Each case runs in a fresh process (peak memory is per process): the run
alone, and the run plus the animation, so the animation's own cost shows. Prints JSON."""

import argparse
import resource
import subprocess
import sys
import time
from pathlib import Path

from results_file import report

CASE = """
import pathlib, sys, tempfile, time
from formation.scenarios import load_scenario, run
result = run(load_scenario("obstacle_optimal"))
start = time.perf_counter()
if sys.argv[1] == "animate":
    from formation.scenarios.plots.animation import animate
    path = animate(result, pathlib.Path(tempfile.mkdtemp()))
print(time.perf_counter() - start)
"""
TARGET_S, TARGET_MB = 8.0, 250.0


def measure(what: str) -> dict[str, float]:
    before = resource.getrusage(resource.RUSAGE_CHILDREN).ru_maxrss
    start = time.perf_counter()
    done = subprocess.run(
        [sys.executable, "-c", CASE, what], capture_output=True, text=True, check=True
    )
    total = time.perf_counter() - start
    peak = resource.getrusage(resource.RUSAGE_CHILDREN).ru_maxrss
    return {
        "seconds": float(done.stdout.strip()),
        "process_seconds": total,
        "peak_mb": max(peak, before) / 1024,
    }


def main() -> None:
    parser = argparse.ArgumentParser(description=__doc__)
    parser.add_argument("--out", type=Path, help="also write the JSON here")
    args = parser.parse_args()
    alone = measure("run")
    animated = measure("animate")
    result = {
        "run_alone": alone,
        "run_and_animation": animated,
        "animation_seconds": animated["seconds"],
        "peak_mb": animated["peak_mb"],
        "within_targets": animated["seconds"] <= TARGET_S and animated["peak_mb"] <= TARGET_MB,
        "targets": {"seconds": TARGET_S, "peak_mb": TARGET_MB},
    }
    report(result, args.out)


if __name__ == "__main__":
    main()

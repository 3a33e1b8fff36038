"""docs/robustness.md's sweep example, run as a user runs it: ``formation sweep`` of
``obstacle_line`` over three length noises, four seeds each, from the shell, without figures.
Keeps the table it prints, the rollouts, its wall time (s) and the machine's cores; the page's
copy of the table is written from it by ``python docs/sweep_example_table.py --write``. Prints JSON;
``--out FILE`` also writes it (``benchmarks/results/sweep_example.json``)."""

import argparse
import os
import subprocess
import sys
import tempfile
import time
from pathlib import Path

from results_file import report

ARGS = (
    "sweep",
    "obstacle_line",
    "--set",
    "sensing.noise_l=0,0.01,0.05",
    "--set",
    "sensing.noise_psi=0.01",
    "--seeds",
    "4",
)


def main() -> None:
    parser = argparse.ArgumentParser(description=__doc__)
    parser.add_argument("--out", type=Path, help="also write the JSON here")
    args = parser.parse_args()
    with tempfile.TemporaryDirectory() as folder:
        command = [sys.executable, "-m", "formation", *ARGS, "--no-plots", "--out", folder + "/s"]
        start = time.perf_counter()
        done = subprocess.run(command, capture_output=True, text=True, check=True)
        wall = time.perf_counter() - start
    table = [line for line in done.stdout.splitlines() if not line.startswith("-> ")]
    result = {
        "command": " ".join(("formation", *ARGS)),
        "table": table,
        "rollouts": sum(int(line.split()[-7]) for line in table[1:]),
        "wall_s": wall,
        "cores": os.cpu_count(),
    }
    report(result, args.out)


if __name__ == "__main__":
    main()

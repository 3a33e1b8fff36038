"""The floor under any rollout that calls libm as the laws need: on the 10,001-robot star of
``rollout_peers.py`` (l–ψ followers on the lead robot, RK4), the CPU time of the libm calls
alone (``libm_floor.c``: per robot and RK4 stage one sincos of its heading, per follower and
stage one atan2 of its bearing error, on arguments recorded from the rollout) against the
vectorised NumPy rollout's, interleaved, ``--repeats`` times. An engine bit for bit with
CasADi's VM calls the same libm functions as many times, so its time over NumPy's cannot go
under this ratio. Writes JSON with ``--out``."""

import argparse
import ctypes
import os
import statistics
import time
from pathlib import Path
from typing import Any

import numpy as np
from results_file import report
from rollout_peers import DT, setup
from rollout_references import REFERENCE_FLAGS, Floats, Problem, numpy_rollout

from formation.control.engine.compiler import build_shared

HERE = Path(__file__).parent
STAGES = 4
"""RK4: the laws and the headings' cos and sin at four stages of every step."""


def arguments(problem: Problem, pose: Floats) -> tuple[Floats, Floats, Floats]:
    """Each sample's headings and each follower's bearing-error atan2 arguments (as the laws
    compute them from the relative vector in the lead robot's frame), (steps, R) each."""
    x, y, theta = (np.ascontiguousarray(pose[:-1, :, k]) for k in range(3))
    rx = x + problem.d * np.cos(theta) - x[:, :1]
    ry = y + problem.d * np.sin(theta) - y[:, :1]
    cl, sl = np.cos(theta[:, :1]), np.sin(theta[:, :1])
    along, across = rx * cl + ry * sl, ry * cl - rx * sl
    cd, sd = np.cos(problem.psi_d), np.sin(problem.psi_d)
    return theta, sd * along - cd * across, cd * along + sd * across


def main() -> None:
    parser = argparse.ArgumentParser(description=__doc__)
    parser.add_argument("--robots", type=int, default=10001)
    parser.add_argument("--steps", type=int, default=300)
    parser.add_argument("--repeats", type=int, default=5)
    parser.add_argument("--out", type=Path, help="also write the JSON here")
    args = parser.parse_args()
    formation, motion, start = setup(args.robots, args.steps, False)
    problem = Problem.of(formation, start, motion.stage_controls(DT, args.steps), DT)
    source = (HERE / "libm_floor.c").read_text()
    library = ctypes.CDLL(str(build_shared(source, "libm_floor", REFERENCE_FLAGS).path))
    pose, _ = numpy_rollout(problem)
    theta, num, den = arguments(problem, pose)
    work = [np.empty(args.robots) for _ in range(3)]

    def pointer(a: Floats) -> Any:
        return a.ctypes.data_as(ctypes.POINTER(ctypes.c_double))

    def floor() -> None:
        library.libm_floor(
            ctypes.c_longlong(args.steps),
            ctypes.c_longlong(STAGES),
            ctypes.c_longlong(args.robots),
            *(pointer(a) for a in (theta, num, den, *work)),
        )

    load = os.getloadavg()[0]
    times: dict[str, list[float]] = {"libm": [], "numpy": []}
    for _ in range(args.repeats):
        for name, call in (("libm", floor), ("numpy", lambda: numpy_rollout(problem))):
            t0 = time.process_time()
            call()
            times[name].append(time.process_time() - t0)
    ratios = [f / n for f, n in zip(times["libm"], times["numpy"], strict=True)]
    report(
        {
            "note": "CPU time (time.process_time), interleaved, medians",
            "robots": args.robots,
            "steps": args.steps,
            "repeats": args.repeats,
            "calls": {
                "sincos": STAGES * args.steps * args.robots,
                "atan2": STAGES * args.steps * (args.robots - 1),
            },
            "cpu_s": {name: statistics.median(t) for name, t in times.items()},
            "libm_over_numpy": statistics.median(ratios),
            "load_average_start": load,
            "load_average_end": os.getloadavg()[0],
            "samples_cpu_s": times,
        },
        args.out,
    )


if __name__ == "__main__":
    main()

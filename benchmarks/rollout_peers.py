"""The compiled engine against the rollouts a skilled user would write of the same laws
(``rollout_references.py``): vectorised NumPy and a structure-of-arrays C loop, on stars of
l–ψ followers (every follower on the lead robot), RK4, poses and commands stored every step.

For each size and step count the three run interleaved, ``--repeats`` times, each timed in
CPU time (the machine is shared); a ratio is the median of the repeats' ratios (the medians'
ratio is kept too). Each reference's poses and commands are checked against the engine's
before its times count: the largest difference relative to the largest pose coordinate, which
must stay under ``--tolerance`` (1e-12: the same arithmetic, rounding apart). The engine's
output memory per robot-sample is measured by tracemalloc and, in a fresh process, by the
growth of its resident set. The SoA loop's own time over NumPy's (``soa_over_numpy``) bounds
what an engine calling the same scalar libm per robot can reach against NumPy. Writes JSON with
``--out``."""

import argparse
import functools
import json
import os
import resource
import statistics
import subprocess
import sys
import time
import tracemalloc
from collections.abc import Callable
from pathlib import Path
from typing import Any

import numpy as np
from rollout_references import LAWS_ONLY, Floats, Problem, SoaRollout, numpy_rollout, star

from formation.control import SegmentMotion, Simulator
from formation.control.analysis.stability import nominal
from formation.control.engine.trajectory import Trajectory
from formation.control.model.formation import Formation

DT = 0.01
SPEED = 1.0
LIMITS = {"v_max": 2.0, "w_max": 2.0, "a_max": 1.0, "alpha_max": 4.0}
"""The actuator limits of the rows with limits: set, so that every stage computes them."""


def setup(robots: int, steps: int, limits: bool) -> tuple[Formation, SegmentMotion, Floats]:
    """The star, the lead robot's straight line and start poses near the shape (a few cm off,
    seeded, so that the laws have work to do)."""
    formation = star(robots, **(LIMITS if limits else {}))
    start = nominal(formation)
    start[1:] += np.random.default_rng(36).normal(0.0, 0.03, (robots - 1, 3))
    return formation, SegmentMotion.constant(SPEED, 0.0, steps * DT), start


def difference(pose: Floats, control: Floats, run: Trajectory) -> float:
    """The largest difference of poses and commands from the engine's, relative to the largest
    pose coordinate (at least 1)."""
    scale = max(1.0, float(np.abs(run.pose).max()))
    gap = max(float(np.abs(pose - run.pose).max()), float(np.abs(control - run.control).max()))
    return gap / scale


def cpu(call: Callable[[], Any]) -> tuple[float, Any]:
    t0 = time.process_time()
    result = call()
    return time.process_time() - t0, result


def paired(engine: list[float], peer: list[float]) -> float:
    """The median of the ratios of runs side by side (each repeat's load is shared by both)."""
    return statistics.median(e / p for e, p in zip(engine, peer, strict=True))


def compare(
    robots: int, steps: int, limits: bool, repeats: int, tolerance: float
) -> dict[str, Any]:
    """One row: the three rollouts interleaved ``repeats`` times, CPU seconds and agreement."""
    formation, motion, start = setup(robots, steps, limits)
    simulator = Simulator(formation, LAWS_ONLY, backend="c")
    problem = Problem.of(formation, start, motion.stage_controls(DT, steps), DT)
    soa = SoaRollout()
    times: dict[str, list[float]] = {"engine": [], "numpy": [], "soa": []}
    gaps = {"numpy": 0.0, "soa": 0.0}
    for _ in range(repeats):
        seconds, run = cpu(lambda: simulator.run(motion, start, DT, steps))
        assert run.diverged is None
        times["engine"].append(seconds)
        rollouts: tuple[tuple[str, Callable[[Problem], tuple[Floats, Floats]]], ...] = (
            ("numpy", numpy_rollout),
            ("soa", soa.run),
        )
        for name, rollout in rollouts:
            seconds, (pose, control) = cpu(functools.partial(rollout, problem))
            times[name].append(seconds)
            gaps[name] = max(gaps[name], difference(pose, control, run))
            del pose, control
            if gaps[name] > tolerance:
                raise AssertionError(f"{name} differs from the engine by {gaps[name]:.1e}")
        del run
    median = {name: statistics.median(t) for name, t in times.items()}
    row = {
        "robots": robots,
        "steps": steps,
        "limits": limits,
        "cpu_s": median,
        "engine_over_numpy": paired(times["engine"], times["numpy"]),
        "engine_over_soa": paired(times["engine"], times["soa"]),
        "soa_over_numpy": paired(times["soa"], times["numpy"]),
        "medians_engine_over_numpy": median["engine"] / median["numpy"],
        "medians_engine_over_soa": median["engine"] / median["soa"],
        "max_relative_difference": gaps,
        "samples_cpu_s": times,
    }
    print(json.dumps({k: v for k, v in row.items() if k != "samples_cpu_s"}), file=sys.stderr)
    return row


def _rss_kib(field: str) -> int:
    for line in Path("/proc/self/status").read_text().splitlines():
        if line.startswith(field + ":"):
            return int(line.split()[1])
    raise RuntimeError(f"no {field} in /proc/self/status")


def stored_bytes(trajectory: Trajectory) -> int:
    """The bytes a trajectory's series hold, each memory once (a series may be a view of
    another: the laws' commands of the commands with the filter off); a constant view (a series
    the formation cannot make) holds none."""
    series = (
        trajectory.t,
        trajectory.pose,
        trajectory.control,
        trajectory.sin_gap,
        trajectory.mode,
        trajectory.obstacle,
        trajectory.nominal,
        trajectory.filtered,
    )
    arrays = {(a.ctypes.data, a.nbytes): a for a in series if a is not None}
    return sum(a.nbytes for a in arrays.values() if 0 not in a.strides)


def memory_child(robots: int, steps: int) -> dict[str, float]:
    """In this (fresh) process: the engine's output bytes per robot-sample, by tracemalloc's
    peak during ``run`` and by the growth of the resident set's high-water mark."""
    formation, motion, start = setup(robots, steps, False)
    simulator = Simulator(formation, LAWS_ONLY, backend="c")
    simulator.run(motion, start, DT, 2)
    before = _rss_kib("VmRSS")
    trajectory = simulator.run(motion, start, DT, steps)
    grown = (_rss_kib("VmHWM") - before) * 1024
    samples = robots * (steps + 1)
    kept = stored_bytes(trajectory)
    del trajectory
    tracemalloc.start()
    simulator.run(motion, start, DT, steps)
    peak = tracemalloc.get_traced_memory()[1]
    tracemalloc.stop()
    return {
        "robots": robots,
        "steps": steps,
        "trajectory_bytes_per_robot_sample": kept / samples,
        "tracemalloc_peak_bytes_per_robot_sample": peak / samples,
        "rss_growth_bytes_per_robot_sample": grown / samples,
        "rss_growth_bytes": grown,
        "max_rss_bytes": resource.getrusage(resource.RUSAGE_SELF).ru_maxrss * 1024,
    }


def memory(robots: int, steps: int) -> dict[str, float]:
    """:func:`memory_child` in a fresh interpreter."""
    child = [sys.executable, __file__, "--memory-child", str(robots), str(steps)]
    out = subprocess.run(child, check=True, capture_output=True, text=True).stdout
    found: dict[str, float] = json.loads(out)
    return found


def main() -> None:
    parser = argparse.ArgumentParser(description=__doc__)
    parser.add_argument("--sizes", type=int, nargs="+", default=[1001, 10001])
    parser.add_argument("--steps", type=int, nargs="+", default=[300, 1000])
    parser.add_argument("--limited-steps", type=int, default=300, help="rows with limits set")
    parser.add_argument("--repeats", type=int, default=5)
    parser.add_argument("--tolerance", type=float, default=1e-12)
    parser.add_argument("--memory-child", type=int, nargs=2, help=argparse.SUPPRESS)
    parser.add_argument(
        "--memory-into", type=Path, help="measure only the memory, into this results file"
    )
    parser.add_argument("--out", type=Path, help="also write the JSON here")
    args = parser.parse_args()
    if args.memory_child:
        print(json.dumps(memory_child(*args.memory_child)))
        return
    if args.memory_into:
        found = json.loads(args.memory_into.read_text())
        found["memory"] = memory(found["numpy_robots"], max(int(r["steps"]) for r in found["rows"]))
        args.memory_into.write_text(json.dumps(found, indent=2) + "\n")
        return
    load = os.getloadavg()[0]
    rows = [
        compare(r, s, False, args.repeats, args.tolerance) for s in args.steps for r in args.sizes
    ]
    if args.limited_steps:
        rows += [
            compare(r, args.limited_steps, True, args.repeats, args.tolerance) for r in args.sizes
        ]
    big, small = max(args.sizes), min(args.sizes)
    result = {
        "note": "CPU time (time.process_time), the three rollouts interleaved, medians; "
        "2 cores shared with other work",
        "repeats": args.repeats,
        "dt": DT,
        "tolerance": args.tolerance,
        "load_average_start": load,
        "load_average_end": os.getloadavg()[0],
        "limits": LIMITS,
        "engine_over_numpy": {
            str(r["steps"]): r["engine_over_numpy"]
            for r in rows
            if r["robots"] == big and not r["limits"]
        },
        "engine_over_soa": {
            str(r["steps"]): r["engine_over_soa"]
            for r in rows
            if r["robots"] == small and not r["limits"]
        },
        "soa_over_numpy": {
            str(r["steps"]): r["soa_over_numpy"]
            for r in rows
            if r["robots"] == big and not r["limits"]
        },
        "numpy_robots": big,
        "soa_robots": small,
        "memory": memory(big, max(args.steps)),
        "rows": rows,
    }
    text = json.dumps(result, indent=2) + "\n"
    if args.out is not None:
        args.out.write_text(text)
    print(text)


if __name__ == "__main__":
    main()

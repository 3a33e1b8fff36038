"""Rollout speed in robot-steps per second: a plain Python/NumPy loop, CasADi's virtual machine,
the generated C, and a hand-written C loop of the same math (``reference_rollout.c``).

A V formation (two l–ψ chains behind the leader) of ``--robots`` robots for ``--duration`` s at
``--dt`` (default: 31 robots, 20 s at 1 ms). The Python loop runs ``--python-steps`` steps
only (it is slow) and is scaled. Prints a table, or JSON with ``--json``.

The comparisons run with the safety filter off: the Python and hand-written loops have none.

``--scale`` measures instead the compiled engine's throughput at 31, 1001 and 10,001 robots
(``--sizes``), for a star V (every follower on the lead robot) and a tree of depth at most 8,
``--scale-steps`` steps of 10 ms with the safety filter off, and a tenth of them with it on as
it is by default for the star (every robot's filter senses its nearest neighbours at any
range: its QP, not the neighbour search, takes most of the time; the tree's start puts robots
on one another, where the filter's command leaves the engine's bounds), with the engine's
one-off compile time apart and the memory the rollout's arrays take (tracemalloc's peak, per
robot-sample)."""

import argparse
import atexit
import ctypes
import json
import math
import os
import shutil
import statistics
import sys
import tempfile
import time
from pathlib import Path
from typing import Any

import numpy as np
from rollout_references import REFERENCE_FLAGS

from formation.control import Follower, Formation, LPsiLaw, SegmentMotion, Simulator
from formation.control.analysis.stability import depths
from formation.control.engine.compiler import build_shared
from formation.control.engine.settings import LoopSettings
from formation.control.laws.barrier import SafetyFilter

HERE = Path(__file__).parent
UNFILTERED = LoopSettings(barrier=SafetyFilter(enabled=False))
FILTER_SHARE = 10
"""The filter-on rows of ``--scale`` run 1/FILTER_SHARE of ``--scale-steps``."""


def v_formation(robots: int, d: float = 0.1) -> Formation:
    followers = []
    for i in range(1, robots):
        side = 1 if i % 2 else -1
        leader = "R0" if i <= 2 else f"R{i - 2}"
        followers.append(Follower(f"R{i}", LPsiLaw(leader, 1.0, side * 2.5)))
    return Formation("R0", tuple(followers), d)


def at_shape(formation: Formation) -> np.ndarray:
    start = np.zeros((len(formation.names), 3))
    for j in formation.order:
        law = formation.followers[j].law
        lead = start[formation.index(law.leaders[0])]
        bearing = lead[2] + law.desired[1]
        c = lead[:2] + law.desired[0] * np.array([math.cos(bearing), math.sin(bearing)])
        start[j + 1] = (c[0] - formation.d, c[1], 0.0)
    return start


class Laws:
    """The formation's numbers as arrays, robot-indexed (entry 0, the leader, unused)."""

    def __init__(self, formation: Formation) -> None:
        r = len(formation.names)
        self.leader = np.zeros(r, dtype=np.int64)
        self.l_d, self.psi_d, self.gains = np.zeros(r), np.zeros(r), np.zeros((r, 2))
        for j, f in enumerate(formation.followers):
            self.leader[j + 1] = formation.index(f.law.leaders[0])
            self.l_d[j + 1], self.psi_d[j + 1] = f.law.desired
            self.gains[j + 1] = f.gains
        self.d = formation.d


def python_rollout(laws: Laws, start: np.ndarray, v: float, dt: float, steps: int) -> np.ndarray:
    """The same closed loop as a Python loop over steps and robots, RK4."""
    d, robots = laws.d, len(start)

    def rhs(pose: np.ndarray) -> np.ndarray:
        u = np.zeros((robots, 2))
        u[0] = (v, 0.0)
        for i in range(1, robots):
            lead = laws.leader[i]
            cf, sf = math.cos(pose[i, 2]), math.sin(pose[i, 2])
            cl, sl = math.cos(pose[lead, 2]), math.sin(pose[lead, 2])
            rx, ry = pose[i, 0] + d * cf - pose[lead, 0], pose[i, 1] + d * sf - pose[lead, 1]
            length = math.hypot(rx, ry)
            along, across = rx * cl + ry * sl, ry * cl - rx * sl
            cd, sd = math.cos(laws.psi_d[i]), math.sin(laws.psi_d[i])
            e_psi = math.atan2(sd * along - cd * across, cd * along + sd * across)
            cg, sg = (rx * cf + ry * sf) / length, (ry * cf - rx * sf) / length
            vl, wl = u[lead]
            a = laws.gains[i, 0] * (laws.l_d[i] - length) + vl * along / length
            b = laws.gains[i, 1] * length * e_psi - vl * across / length + length * wl
            u[i] = (a * cg - b * sg, (a * sg + b * cg) / d)
        return np.stack([u[:, 0] * np.cos(pose[:, 2]), u[:, 0] * np.sin(pose[:, 2]), u[:, 1]], 1)

    pose = start.copy()
    for _ in range(steps):
        k1 = rhs(pose)
        k2 = rhs(pose + dt / 2 * k1)
        k3 = rhs(pose + dt / 2 * k2)
        k4 = rhs(pose + dt * k3)
        pose = pose + dt / 6 * (k1 + 2 * k2 + 2 * k3 + k4)
    return pose


def hand_written(
    laws: Laws, start: np.ndarray, v: float, dt: float, steps: int
) -> tuple[float, np.ndarray]:
    """(seconds, poses) of the hand-written C loop, compiled as the engine is
    (``rollout_references.REFERENCE_FLAGS``)."""
    source = (HERE / "reference_rollout.c").read_text()
    build = build_shared(source, "reference_rollout", REFERENCE_FLAGS)
    library = ctypes.CDLL(str(build.path))
    robots = len(start)
    pose = np.empty((steps + 1, robots, 3))
    work = np.empty(21 * robots)

    def ptr(a: np.ndarray, kind: Any = ctypes.c_double) -> Any:
        return a.ctypes.data_as(ctypes.POINTER(kind))

    t0 = time.process_time()
    library.reference_rollout(
        ctypes.c_longlong(steps),
        ctypes.c_longlong(robots),
        ptr(np.ascontiguousarray(start)),
        ptr(laws.leader, ctypes.c_longlong),
        ptr(laws.l_d),
        ptr(laws.psi_d),
        ptr(np.ascontiguousarray(laws.gains)),
        ctypes.c_double(laws.d),
        ctypes.c_double(v),
        ctypes.c_double(0.0),
        ctypes.c_double(dt),
        ptr(pose),
        ptr(work),
    )
    return time.process_time() - t0, pose


def tree_formation(robots: int, branching: int = 4, d: float = 0.1) -> Formation:
    """A tree of l–ψ followers: robot i follows robot (i − 1) // ``branching`` (depth
    log_branching(robots) rounded up: 7 at 10,001 robots)."""
    followers = []
    for i in range(1, robots):
        parent = (i - 1) // branching
        bearing = 2.0 + 0.7 * ((i - 1) % branching) / max(branching - 1, 1)
        side = 1 if i % 2 else -1
        followers.append(Follower(f"R{i}", LPsiLaw(f"R{parent}", 1.0, side * bearing)))
    return Formation("R0", tuple(followers), d)


def scaling(sizes: list[int], steps: int, repeats: int) -> dict[str, Any]:
    """Robot-steps per second of the compiled engine at each size and shape."""
    import tracemalloc

    from formation.scenarios.jobs.compare import v_formation as star_formation

    dt = 0.01
    t0 = time.perf_counter()
    first = Simulator(star_formation(3), backend="c")
    setup_s = time.perf_counter() - t0
    rows: list[dict[str, Any]] = []
    cases = [(UNFILTERED, steps, False), (LoopSettings(), steps // FILTER_SHARE, True)]
    for robots in sizes:
        for shape, build in (("star", star_formation), ("tree", tree_formation)):
            for settings, count, filtered in cases[: 2 if shape == "star" else 1]:
                formation = build(robots)
                motion = SegmentMotion.constant(1.0, 0.0, count * dt)
                start = at_shape(formation)
                t0 = time.perf_counter()
                simulator = Simulator(formation, settings, backend="c")
                prepare_s = time.perf_counter() - t0
                seconds = math.inf
                for _ in range(repeats):  # CPU time, the best of a few: the machine is shared
                    t0 = time.process_time()
                    simulator.run(motion, start, dt, count)
                    seconds = min(seconds, time.process_time() - t0)
                tracemalloc.start()
                trajectory = simulator.run(motion, start, dt, count)
                peak = tracemalloc.get_traced_memory()[1]
                tracemalloc.stop()
                assert trajectory.diverged is None and simulator.compile_time_s == 0.0
                rows.append(
                    {
                        "robots": robots,
                        "shape": shape,
                        "filter": filtered,
                        "depth": int(depths(formation).max()),
                        "steps": count,
                        "prepare_s": prepare_s,
                        "rollout_s": seconds,
                        "robot_steps_per_s": robots * count / seconds,
                        "bytes_per_robot_sample": peak / (robots * (count + 1)),
                    }
                )
                print(json.dumps(rows[-1]), file=sys.stderr, flush=True)
    slowest = {}
    for filtered in (False, True):
        same = [r for r in rows if r["filter"] == filtered]
        slowest[filtered] = max(same[0]["robot_steps_per_s"] / r["robot_steps_per_s"] for r in same)
    return {
        "engine_compile_s": first.compile_time_s,
        "first_simulator_s": setup_s,
        "slowest_over_31": slowest[False],
        "slowest_over_31_filtered": slowest[True],
        "rows": rows,
    }


def _write(path: Path | None, result: dict[str, Any]) -> None:
    if path is not None:
        path.write_text(json.dumps(result, indent=2) + "\n")


def main() -> None:
    parser = argparse.ArgumentParser(description=__doc__)
    parser.add_argument("--robots", type=int, default=31)
    parser.add_argument("--duration", type=float, default=20.0)
    parser.add_argument("--dt", type=float, default=0.001)
    parser.add_argument("--python-steps", type=int, default=1000)
    parser.add_argument("--repeats", type=int, default=5)
    parser.add_argument("--json", action="store_true")
    parser.add_argument("--scale", action="store_true")
    parser.add_argument("--sizes", type=int, nargs="+", default=[31, 1001, 10001])
    parser.add_argument("--scale-steps", type=int, default=1000)
    parser.add_argument("--out", type=Path, help="also write the JSON here")
    parser.add_argument(
        "--keep-cache", action="store_true", help="use the compile cache (default: a fresh one)"
    )
    args = parser.parse_args()
    if not args.keep_cache:  # so that compile_time_s is what building the engine takes
        fresh = tempfile.mkdtemp(prefix="formation-bench-cache-")
        atexit.register(shutil.rmtree, fresh, ignore_errors=True)
        os.environ["FORMATION_CACHE"] = fresh
    if args.scale:
        scaled = scaling(args.sizes, args.scale_steps, args.repeats)
        _write(args.out, scaled)
        print(json.dumps(scaled, indent=2))
        return
    formation = v_formation(args.robots)
    steps = round(args.duration / args.dt)
    start = at_shape(formation)
    motion = SegmentMotion.constant(1.0, 0.0, args.duration)
    laws = Laws(formation)
    robot_steps = args.robots * steps

    rows: list[dict[str, Any]] = []

    def row(name: str, seconds: float, count: int) -> None:
        rows.append({"backend": name, "seconds": seconds, "robot_steps_per_s": count / seconds})

    t0 = time.perf_counter()
    python_pose = python_rollout(laws, start, 1.0, args.dt, args.python_steps)
    row("python-numpy-loop", time.perf_counter() - t0, args.robots * args.python_steps)

    vm = Simulator(formation, UNFILTERED, backend="casadi")
    t0 = time.perf_counter()
    vm_run = vm.run(motion, start, args.dt, steps)
    row("casadi-vm", time.perf_counter() - t0, robot_steps)

    c = Simulator(formation, UNFILTERED, backend="c")
    c.run(motion, start, args.dt, 10)
    generated, hand = [], []
    for _ in range(args.repeats):  # interleaved, CPU time: the machine is shared
        t0 = time.process_time()
        c_run = c.run(motion, start, args.dt, steps)
        generated.append(time.process_time() - t0)
        seconds, hand_pose = hand_written(laws, start, 1.0, args.dt, steps)
        hand.append(seconds)
    row("generated-c", statistics.median(generated), robot_steps)
    row("hand-written-c", statistics.median(hand), robot_steps)

    result = {
        "robots": args.robots,
        "steps": steps,
        "dt": args.dt,
        "compile_time_s": c.compile_time_s,
        "generated_over_hand_written": statistics.median(
            g / h for g, h in zip(generated, hand, strict=True)
        ),
        "max_difference_c_vs_vm": float(np.abs(c_run.pose - vm_run.pose).max()),
        "max_difference_c_vs_hand_written": float(np.abs(c_run.pose - hand_pose).max()),
        "max_difference_python_vs_c": float(
            np.abs(python_pose - c_run.pose[args.python_steps]).max()
        ),
        "rows": rows,
    }
    _write(args.out, result)
    if args.json:
        print(json.dumps(result, indent=2))
        return
    print(f"{args.robots} robots, {steps} steps of {args.dt:g} s")
    for r in rows:
        rate = r["robot_steps_per_s"]
        print(f"{r['backend']:>18}  {r['seconds']:8.3f} s  {rate:14.0f} robot-steps/s")
    print(f"generated C / hand-written C: {result['generated_over_hand_written']:.2f}x")
    for key in (
        "max_difference_c_vs_vm",
        "max_difference_c_vs_hand_written",
        "max_difference_python_vs_c",
    ):
        print(f"{key}: {result[key]:.1e}")


if __name__ == "__main__":
    main()

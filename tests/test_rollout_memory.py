"""A rollout keeps what its formation can make and no more: a star of l–ψ followers with the
safety filter off stores poses, commands and one byte of mode a robot-sample; the series it
cannot make read as they would (no determinant, no obstacle, the laws' commands unfiltered)."""

import sys
import tracemalloc
from pathlib import Path

import numpy as np

sys.path.insert(0, str(Path(__file__).resolve().parent.parent / "benchmarks"))

from rollout_references import LAWS_ONLY, star

from formation.control import SegmentMotion, Simulator
from formation.control.analysis.stability import nominal
from formation.control.laws.barrier import Status

ROBOTS, STEPS, DT = 201, 400, 0.01


def test_an_lpsi_star_keeps_at_most_48_bytes_a_robot_sample() -> None:
    formation = star(ROBOTS)
    simulator = Simulator(formation, LAWS_ONLY, backend="c")
    start = nominal(formation)
    motion = SegmentMotion.constant(1.0, 0.0, STEPS * DT)
    simulator.run(motion, start, DT, 2)
    tracemalloc.start()
    run = simulator.run(motion, start, DT, STEPS)
    peak = tracemalloc.get_traced_memory()[1]
    tracemalloc.stop()
    assert run.diverged is None
    assert peak / (ROBOTS * (STEPS + 1)) <= 48
    assert np.all(np.isnan(run.sin_gap)) and np.all(run.obstacle == -1)
    assert run.nominal is not None and np.array_equal(run.nominal, run.control)
    assert np.all(run.filtered == Status.NOMINAL)
    assert run.mode.shape == run.obstacle.shape == run.sin_gap.shape == (STEPS + 1, ROBOTS)


def test_what_is_not_kept_reads_as_the_vm_computes_it() -> None:
    formation = star(5, v_max=1.2)
    start = nominal(formation)
    start[1:] += np.random.default_rng(5).normal(0.0, 0.2, (4, 3))
    motion = SegmentMotion(((1.0, 1.0, 0.0), (1.0, 1.0, 0.6)))
    c = Simulator(formation, LAWS_ONLY, backend="c").run(motion, start, DT, 150)
    vm = Simulator(formation, LAWS_ONLY, backend="casadi").run(motion, start, DT, 150)
    for name in ("pose", "control", "sin_gap", "mode", "obstacle", "nominal", "filtered"):
        np.testing.assert_array_equal(getattr(c, name), getattr(vm, name), err_msg=name)

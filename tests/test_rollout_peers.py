"""The baselines ``benchmarks/rollout_peers.py`` times the engine against run the engine's own
computation: vectorised NumPy and the structure-of-arrays C loop agree with the engine's
poses and commands on a small star, off its shape, the lead robot turning, with and without
actuator limits that bind."""

import sys
from pathlib import Path

import numpy as np
import pytest

sys.path.insert(0, str(Path(__file__).resolve().parent.parent / "benchmarks"))

from rollout_references import LAWS_ONLY, Problem, SoaRollout, numpy_rollout, star

from formation.control import SegmentMotion, Simulator
from formation.control.analysis.stability import nominal

TOLERANCE = 1e-9
"""m, rad, m/s and rad/s over 300 steps: rounding apart (libm against NumPy's trigonometry,
the generated code's order of operations), the rollouts are the same arithmetic."""

BINDING = {"v_max": 1.05, "w_max": 0.6, "v_min": -0.2, "a_max": 0.8, "alpha_max": 3.0}


@pytest.fixture(scope="module")
def soa() -> SoaRollout:
    return SoaRollout()


@pytest.mark.parametrize("limits", [{}, BINDING], ids=["no-limits", "binding-limits"])
def test_references_agree_with_the_engine(soa: SoaRollout, limits: dict[str, float]) -> None:
    formation = star(9, **limits)
    start = nominal(formation)
    start[1:] += np.random.default_rng(3).normal(0.0, 0.3, (8, 3))
    motion = SegmentMotion(((1.0, 1.0, 0.0), (1.0, 1.0, 0.6), (1.0, 0.5, -0.4)))
    dt, steps = 0.01, 300
    run = Simulator(formation, LAWS_ONLY, backend="c").run(motion, start, dt, steps)
    assert run.diverged is None
    problem = Problem.of(formation, start, motion.stage_controls(dt, steps), dt)
    if limits:  # the limits bind: a rollout without them would differ
        unlimited = Problem.of(star(9), start, motion.stage_controls(dt, steps), dt)
        assert np.abs(numpy_rollout(unlimited)[1] - run.control).max() > 1e-3
    for pose, control in (numpy_rollout(problem), soa.run(problem)):
        assert pose.shape == run.pose.shape and control.shape == run.control.shape
        assert np.abs(pose - run.pose).max() < TOLERANCE
        assert np.abs(control - run.control).max() < TOLERANCE

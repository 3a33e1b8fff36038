"""The leader's plan keeps its velocity limits over every whole interval, not only at its
collocation points: the exact extrema of its polynomials, checked against dense sampling."""

import numpy as np
import pytest

from formation.planner import Planner
from formation.planner.limits import LIMIT_TOL, command_range
from formation.scenarios import loads_scenario
from formation.scenarios.spec.load import read_scenario_text

EDITS = {
    # Before the limits were certified: ω reached 0.2507 (w_max 0.25) and v 0.70005 (v_max 0.7).
    "velocity": {"w_max": "0.25", "intervals": "10"},
    "effort": {"cost": '"effort"', "v_max": "0.7", "intervals": "10"},
}


def _problem(edits: dict[str, str]):
    text, source = read_scenario_text("parallel_parking")
    lines = []
    for line in text.splitlines():
        key = line.split("=")[0].strip()
        lines.append(f"{key} = {edits[key]}" if key in edits and "=" in line else line)
    return loads_scenario("\n".join(lines), source).planning


@pytest.mark.parametrize("cost", EDITS)
def test_a_tight_plan_keeps_its_limits_between_its_points(cost):
    problem = _problem(EDITS[cost])
    result = Planner(problem).solve()
    t = np.linspace(0.0, result.duration * (1 - 1e-12), 20_001)
    dense = result.velocity_at(t)
    v_max = problem.v_max or np.inf
    w_max = problem.w_max or np.inf
    assert dense[:, 0].max() <= v_max + LIMIT_TOL and dense[:, 0].min() >= problem.v_min - LIMIT_TOL
    assert np.abs(dense[:, 1]).max() <= w_max + LIMIT_TOL
    # The certificate is exact: the samples reach it, and never pass it.
    extent = result.command_range
    assert extent is not None
    assert (dense.min(axis=0) >= extent[:, 0] - 1e-12).all()
    assert (dense.max(axis=0) <= extent[:, 1] + 1e-12).all()
    np.testing.assert_allclose(dense.min(axis=0), extent[:, 0], atol=1e-6)
    np.testing.assert_allclose(dense.max(axis=0), extent[:, 1], atol=1e-6)
    # And the limit is active: the plan uses what it may.
    bound = w_max if cost == "velocity" else v_max
    used = np.abs(dense[:, 1]).max() if cost == "velocity" else dense[:, 0].max()
    assert used > bound - 2e-3


def test_the_range_of_each_interval_is_its_polynomials():
    result = Planner(_problem({"intervals": "6"})).solve()
    per_interval = command_range(result)
    h = result.duration / result.intervals
    for k in range(result.intervals):
        t = np.linspace(k * h, (k + 1) * h * (1 - 1e-12), 4001)
        dense = result.velocity_at(t)
        np.testing.assert_allclose(dense.min(axis=0), per_interval[k, :, 0], atol=1e-7)
        np.testing.assert_allclose(dense.max(axis=0), per_interval[k, :, 1], atol=1e-7)

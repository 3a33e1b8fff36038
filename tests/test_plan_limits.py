"""The leader's plan keeps its velocity limits over every whole interval, not only at its
collocation points: the exact extrema of its polynomials, checked against dense sampling."""

from dataclasses import replace

import numpy as np
import pytest

from formation.planner import Planner
from formation.planner.clearance import least_on_interval
from formation.planner.limits import LIMIT_TOL, command_range, limit_excess, polynomial_range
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


def _range_of_rows(poly):
    """:func:`polynomial_range` the general way: the least of each polynomial and of its
    negation, from :func:`~formation.planner.clearance.least_on_interval`'s rows."""
    n = poly.shape[0]
    rows = np.concatenate([poly[..., 0], poly[..., 1], -poly[..., 0], -poly[..., 1]])
    least = least_on_interval(rows).reshape(4, n)
    return np.stack([np.stack([least[0], least[1]], -1), -np.stack([least[2], least[3]], -1)], -1)


def test_the_quadratic_range_is_the_general_one_bit_for_bit():
    rng = np.random.default_rng(3)
    poly = rng.standard_normal((400, 3, 2)) * 10.0 ** rng.uniform(-4, 2, (400, 1, 1))
    poly[:40, 0] = 0.0  # a line: no stationary point
    poly[40:80, 1] = -2.0 * poly[40:80, 0]  # stationary at τ = 1 exactly
    poly[80:120, 1] = 0.0  # at τ = 0
    assert np.array_equal(polynomial_range(poly), _range_of_rows(poly))


def test_the_excess_is_the_stacked_differences_bit_for_bit():
    rng = np.random.default_rng(4)
    extent = rng.standard_normal((30, 2, 2))
    problem = _problem(EDITS["velocity"])
    for limits in ({}, {"v_max": None, "w_max": None}, {"v_min": -0.3}):
        bounded = replace(problem, **limits)
        v_hi = np.inf if bounded.v_max is None else bounded.v_max
        w_hi = np.inf if bounded.w_max is None else bounded.w_max
        lower, upper = np.array([bounded.v_min, -w_hi]), np.array([v_hi, w_hi])
        want = np.stack([lower - extent[..., 0], extent[..., 1] - upper], axis=-1)
        assert np.array_equal(limit_excess(None, bounded, extent), want)

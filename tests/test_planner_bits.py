"""The planner's shortcuts around its solver give what they replace bit for bit: each against
the NumPy it stands for, on values a re-solve meets and on edges."""

from dataclasses import replace

import numpy as np
import pytest

from formation.control.model.geometry import planar_length
from formation.control.model.obstacles import Disc
from formation.planner import Mesh, PlanningProblem, solve
from formation.planner.collocation import Collocation, lagrange_basis
from formation.planner.polynomials import counting, locate, spaced
from formation.planner.transcription import Structure, fill_bounds


def test_spaced_is_linspace_bit_for_bit():
    rng = np.random.default_rng(0)
    stops = [*rng.uniform(-100, 100, 500), *10.0 ** rng.uniform(-300, 300, 200), 0.0, -0.0]
    for stop in [*stops, 1e-320, 5.0, 40.0]:
        for count in (1, 2, 3, 51, 200):
            got, want = spaced(float(stop), count), np.linspace(0.0, float(stop), count)
            assert np.array_equal(got, want) and np.array_equal(np.signbit(got), np.signbit(want))


def test_locate_is_the_clipped_division_bit_for_bit():
    rng = np.random.default_rng(1)
    for _ in range(200):
        duration, intervals = float(rng.uniform(0.1, 60.0)), int(rng.integers(1, 80))
        t = np.concatenate([rng.uniform(-1.0, duration + 1.0, 60), np.linspace(0, duration, 7)])
        times = np.clip(np.atleast_1d(t), 0.0, duration)
        h = duration / intervals
        k = np.minimum((times / h).astype(int), intervals - 1)
        got_k, got_local = locate(t, duration, intervals)
        assert np.array_equal(got_k, k) and np.array_equal(got_local, times / h - k)
    assert locate(0.3, 1.0, 2)[0].shape == (1,)


def test_lagrange_basis_is_the_vandermonde_solve_bit_for_bit():
    rng = np.random.default_rng(2)
    for degree in (1, 2, 3, 4):
        tau = Collocation.of(degree, "legendre").tau
        for nodes in (tau, tau[1:]):
            t = rng.uniform(-0.1, 1.1, 300)
            powers = t[:, None] ** np.arange(nodes.size - 1, -1, -1)
            want = powers @ np.linalg.inv(np.vander(nodes, nodes.size))
            assert np.array_equal(lagrange_basis(nodes, t), want)
    assert lagrange_basis([0.0, 1.0], 0.25).shape == (1, 2)


def test_the_distance_is_the_norm_bit_for_bit():
    rng = np.random.default_rng(3)
    a, b = rng.standard_normal((200, 2)) * 30.0, rng.standard_normal((200, 2))
    assert np.array_equal(planar_length(*(a - b).T), np.linalg.norm(a - b, axis=1))


@pytest.mark.parametrize("cost", ["velocity", "effort"])
def test_bounds_made_once_per_limits_are_those_filled_afresh(cost):
    """Problems of one structure, their limits alternating: each problem's bounds are those
    filled for it alone, and tightening one solve's copy leaves the next one's alone."""
    base = PlanningProblem(
        start=(0.0, 0.0, 0.0), goal=(8.0, 1.0, 0.5), duration=10.0, cost=cost, v_max=1.5,
        mesh=Mesh(intervals=12),
    )  # fmt: skip
    tr = Structure.of(base).transcribe()
    problems = [
        replace(base, start=(0.5 * i, -0.2 * i, 0.1 * i), v_max=(1.5, 1.2, None)[i % 3])
        for i in range(6)
    ]
    for problem in problems:
        lbx, ubx = tr.bounds(problem)
        lbg, ubg = tr.constraint_bounds(problem)
        want_x = np.empty(tr.size), np.empty(tr.size)
        fill_bounds(*want_x, tr.layout, tr.structure.model, problem)
        want_g = tr.lbg.copy(), tr.ubg.copy()
        x_lo, x_hi, _, _ = tr.structure.model.bounds(problem)
        bounded = list(tr.structure.model.bounded_states)
        want_g[0][tr.bound_rows], want_g[1][tr.bound_rows] = x_lo[bounded], x_hi[bounded]
        for got, want in zip((lbx, ubx, lbg, ubg), (*want_x, *want_g), strict=True):
            assert np.array_equal(got, want)
        for got in (lbx, ubx, lbg, ubg):
            got[:] = 7.0  # a solve tightens its own copies


def test_the_positions_times_are_the_meshs_bit_for_bit():
    tr = Structure.of(PlanningProblem(start=(0, 0, 0), goal=(1, 0, 0), duration=3.0)).transcribe()
    n, tau = tr.structure.intervals, tr.scheme.tau
    for duration in (3.0, 0.7, 41.3):
        local = np.append(tau[1:], 1.0)
        want = (np.arange(n)[:, None] + local[None, :]).ravel() * duration / n
        assert np.array_equal(tr.position_times(duration), want)
        h = duration / n
        shifted = (np.arange(n)[:, None] + tau[None, 1:]) * h
        assert np.array_equal(tr.point_steps * h, shifted)
        assert np.array_equal(counting(n + 1) * h, np.arange(n + 1) * h)


def test_the_feasibility_checks_centres_are_the_discs_bit_for_bit():
    rng = np.random.default_rng(5)
    for _ in range(300):
        centre, velocity = tuple(rng.uniform(-20, 20, 2)), tuple(rng.uniform(-2, 2, 2))
        disc, t = Disc(centre, 0.5, velocity), float(rng.uniform(0, 60))
        assert list(disc.center_at(t)) == solve._centre_at(disc, t)
    walk = Disc.along([(0.0, 1.0, 2.0), (4.0, 3.0, -1.0)], 0.4)
    assert list(walk.center_at(1.3)) == solve._centre_at(walk, 1.3)

"""The planner's shortcuts around its solver give what they replace bit for bit: each against
the NumPy it stands for, on values a re-solve meets and on edges."""

import numpy as np

from formation.planner.collocation import Collocation, lagrange_basis
from formation.planner.polynomials import locate, spaced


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

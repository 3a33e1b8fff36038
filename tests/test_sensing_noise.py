"""Sensing noise: a seed's draws are made once per process and scaled for each noise (a
sweep's variants of one seed drew them anew for each, 0.75 ms a variant), the same numbers to
the bit as drawing them, and no caller can change them."""

import numpy as np
import pytest

from formation.control.laws import sensing
from formation.control.laws.sensing import Sensing


def test_a_seeds_draws_are_made_once_and_scaled_for_each_noise(monkeypatch):
    sensing._kept_draws.cache_clear()
    made = []
    default_rng = np.random.default_rng

    def counted(seed):
        made.append(seed)
        return default_rng(seed)

    monkeypatch.setattr(np.random, "default_rng", counted)
    quiet, loud = Sensing(noise_l=0.01, seed=5), Sensing(noise_l=0.02, noise_w=0.1, seed=5)
    a, b = quiet.noise(301, 3), loud.noise(301, 3)
    assert made == [5]
    drawn = default_rng(5).standard_normal((301, 3, 2, 4))
    assert np.array_equal(a, drawn * np.array([0.01, 0.0, 0.0, 0.0]))
    assert np.array_equal(b, drawn * np.array([0.02, 0.0, 0.0, 0.1]))
    a[:] = 1.0  # a caller's noise is its own
    assert np.array_equal(quiet.noise(301, 3), drawn * np.array([0.01, 0.0, 0.0, 0.0]))
    with pytest.raises(ValueError, match="read-only"):
        sensing._kept_draws(5, (301, 3, 2, 4))[0, 0, 0, 0] = 1.0
    # A large formation's draws are not kept: they would hold their memory.
    kept = sensing._kept_draws.cache_info().currsize
    many = Sensing(noise_l=0.01, seed=5).noise(301, 200)
    assert sensing._kept_draws.cache_info().currsize == kept
    assert np.array_equal(many, default_rng(5).standard_normal((301, 200, 2, 4)) * [0.01, 0, 0, 0])

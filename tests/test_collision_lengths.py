"""The collision check's lengths, taken coordinate by coordinate (a quarter of their cost), are
NumPy's norms of the stacked vectors to the bit: every gap and bound it reports is unchanged."""

import numpy as np

from formation.control.analysis import collision


def test_lengths_and_pair_gaps_equal_numpys_norms_bit_for_bit():
    rng = np.random.default_rng(7)
    for scale in (1e-9, 1.0, 1e3, 1e150):
        pose = rng.standard_normal((301, 5, 3)) * scale  # xy a strided view, as a rollout's
        xy = pose[..., :2]
        d = np.diff(xy, axis=0)
        assert np.array_equal(collision._length(d[..., 0], d[..., 1]), np.linalg.norm(d, axis=-1))
        i, j = np.triu_indices(5, k=1)
        expected = np.linalg.norm(xy[:, i] - xy[:, j], axis=-1) - 2 * 0.15
        assert np.array_equal(collision._pair_gaps(xy, i, j, 0.15), expected)

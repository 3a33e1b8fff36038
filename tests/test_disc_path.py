"""A disc on a path is where NumPy interpolates its waypoints, to the bit, at a time or an
array of them (its columns are made once: a replanning leader asks thousands of times)."""

import pickle

import numpy as np

from formation.control.model.obstacles import Disc, random_walk


def test_a_disc_on_a_path_is_where_its_waypoints_interpolate():
    walk = random_walk((0.5, -1.0), 0.3, speed=0.5, turn_rate=1.0, seed=3, duration=20.0)
    disc = Disc.along(walk, 0.3)
    rows = np.array(walk)
    for t in (3.21, 0.0, 20.0, 25.0, np.linspace(-1.0, 25.0, 77), np.array([[0.0, 0.5], [1, 30]])):
        expected = np.stack(
            [np.interp(t, rows[:, 0], rows[:, 1]), np.interp(t, rows[:, 0], rows[:, 2])], axis=-1
        )
        assert np.array_equal(disc.center_at(t), expected)
        assert disc.center_at(t).shape == expected.shape
    copied = pickle.loads(pickle.dumps(disc))
    assert copied == disc and np.array_equal(copied.center_at(7.3), disc.center_at(7.3))

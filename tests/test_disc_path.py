"""A disc on a path is where NumPy interpolates its waypoints, to the bit, at a time or an
array of them (its columns are made once: a replanning leader asks thousands of times)."""

import math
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


def test_a_disc_at_one_time_is_where_it_is_among_many_bit_for_bit():
    """A float or int time takes the floats' way (a replanning leader asks thousands of them):
    the same centre as the arrays' way, bit for bit, on a path (at, between, before and after
    its waypoints) and at constant velocity, from integer centres too."""
    walk = Disc.along(
        random_walk((10.0, -8.0), 1.2, speed=0.4, turn_rate=0.3, seed=4, duration=9), 0.5
    )
    discs = [
        walk,
        Disc((1.3, -2.7), 0.4, (0.31, -0.17)),
        Disc((2, 3), 0.4, (1, 0)),
        Disc((1.0, 2.0), 1.0),
    ]
    rng = np.random.default_rng(5)
    times = [0, 3, -1.0, 0.5, 4.25, 9.0, 12.0, 1e9, math.nan, *rng.uniform(-2, 11, 50)]
    for disc in discs:
        for t in [*times, np.float64(2.2)]:
            one = disc.center_at(t)
            among = disc.center_at(np.array([t, 0.7]))[0]
            assert one.shape == (2,) and one.dtype == np.float64
            assert np.array_equal(one, among, equal_nan=True), (disc, t)
            assert np.array_equal(one, disc.center_at(np.asarray(t)), equal_nan=True)

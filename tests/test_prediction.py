"""Discs whose future is not known: timed paths and seeded random walks, what the leader
measures and predicts of them, and the scenario keys that declare them."""

import math
import re

import numpy as np
import pytest
from fixtures import builtin_text

from formation.control.model.obstacles import Disc, random_walk
from formation.control.model.validation import FieldError
from formation.planner import Planner, PlanningProblem
from formation.planner.prediction import UNSEEN_M, Prediction, Predictor
from formation.scenarios import loads_scenario
from formation.scenarios.spec.errors import ScenarioError

PATH = ((-1.0, 0.0, 0.0), (1.0, 2.0, 0.0), (3.0, 2.0, 2.0))


def test_a_disc_on_a_path_moves_straight_between_waypoints_and_stands_beyond():
    disc = Disc.along(PATH, 0.5)
    assert disc.center == (1.0, 0.0) and disc.moving
    np.testing.assert_allclose(
        disc.center_at([-5.0, -1.0, 0.5, 2.0, 3.0, 10.0]),
        [[0, 0], [0, 0], [1.5, 0], [2, 1], [2, 2], [2, 2]],
    )
    assert disc.speed == pytest.approx(1.0)
    assert not Disc.along([(0.0, 1.0, 1.0), (5.0, 1.0, 1.0)], 0.5).moving
    with pytest.raises(FieldError, match="no constant velocity"):
        disc.at(1.0)


@pytest.mark.parametrize(
    ("make", "field"),
    [
        (lambda: Disc((1.0, 0.0), 0.5, path=PATH[::-1]), "path"),
        (lambda: Disc((0.0, 0.0), 0.5, path=PATH), "center"),
        (lambda: Disc((1.0, 0.0), 0.5, (1.0, 0.0), path=PATH), "velocity"),
        (lambda: Disc((1.0, 0.0), 0.5, path=((0.0, math.nan, 0.0),)), "path"),
        (lambda: Disc.along([], 0.5), "path"),
    ],
)
def test_a_path_is_checked(make, field):
    with pytest.raises(FieldError) as raised:
        make()
    assert raised.value.field == field


def test_a_random_walk_is_seeded_and_keeps_its_speed_and_turn_rate():
    walk = random_walk((0.0, 0.0), 0.5, speed=0.4, turn_rate=0.3, seed=7, duration=20.0)
    assert walk == random_walk((0.0, 0.0), 0.5, speed=0.4, turn_rate=0.3, seed=7, duration=20.0)
    assert walk != random_walk((0.0, 0.0), 0.5, speed=0.4, turn_rate=0.3, seed=8, duration=20.0)
    rows = np.array(walk)
    assert rows[0].tolist() == [0.0, 0.0, 0.0] and rows[-1, 0] == 20.0
    steps = np.diff(rows, axis=0)
    np.testing.assert_allclose(np.hypot(steps[:, 1], steps[:, 2]) / steps[:, 0], 0.4)
    headings = np.unwrap(np.arctan2(steps[:, 2], steps[:, 1]))
    assert headings[0] == pytest.approx(0.5)
    assert np.abs(np.diff(headings)).max() <= 0.3 * 0.5 + 1e-12
    assert np.abs(np.diff(headings)).max() > 0.01  # it does turn


def test_the_prediction_of_a_constant_velocity_is_exact_and_of_a_turn_is_wrong_after_it():
    steady = Disc((0.0, -3.0), 0.5, (0.2, 0.6))
    turning = Disc.along([(0.0, 5.0, 0.0), (4.0, 7.0, 0.0), (8.0, 7.0, 2.0)], 0.5)
    predictor = Predictor((steady, turning))
    seen = predictor.predict(2.0, (0.0, 0.0, 0.0))
    assert seen.seen == (True, True)
    np.testing.assert_allclose(seen.discs[0].center, steady.center_at(2.0), atol=1e-12)
    np.testing.assert_allclose(seen.discs[0].velocity, steady.velocity, atol=1e-12)
    np.testing.assert_allclose(seen.discs[1].velocity, (0.5, 0.0), atol=1e-12)
    assert seen.error((steady, turning), 4.0) == pytest.approx(0.0, abs=1e-12)
    # 2 s after the turn the prediction has it 1 m further along x, and 1 m short in y.
    assert seen.error((steady, turning), 6.0) == pytest.approx(math.hypot(1.0, 1.0))


def test_noise_is_repeatable_and_a_disc_out_of_range_is_planned_far_away():
    disc = Disc((0.0, 5.0), 0.5, (0.0, -0.5))
    noisy = Predictor((disc,), Prediction(noise=0.05, seed=3))
    first, again = noisy.predict(1.0, (0, 0, 0)), noisy.predict(1.0, (0, 0, 0))
    assert first.discs == again.discs
    assert (
        first.discs
        != Predictor((disc,), Prediction(noise=0.05, seed=4)).predict(1.0, (0, 0, 0)).discs
    )
    assert 0 < math.dist(first.discs[0].center, disc.center_at(1.0)) < 0.3
    blind = Predictor((disc,), Prediction(range=3.0))
    far = blind.predict(0.0, (0.0, 0.0, 0.0))
    assert far.seen == (False,) and far.discs[0].center == (UNSEEN_M, UNSEEN_M)
    assert far.error((disc,), 2.0) == 0.0
    near = blind.predict(6.0, (0.0, 0.0, 0.0))  # at (0, 2): within 3 m
    assert near.seen == (True,)
    for bad in (dict(window=0.0), dict(noise=-1.0), dict(range=0.0), dict(seed=-1)):
        with pytest.raises(FieldError):
            Prediction(**bad)


def test_the_planner_is_given_predictions_never_a_path():
    problem = PlanningProblem(
        (0.0, 0.0, 0.0), (5.0, 0.0, 0.0), 10.0, obstacles=(Disc.along(PATH, 0.5),)
    )
    with pytest.raises(ValueError, match="prediction"):
        Planner(problem).solve()


def _with_obstacle(text: str, table: str) -> str:
    start = text.index("[[obstacles]]")
    end = text.index("[switching]")
    return text[:start] + table + "\n" + text[end:]


def test_scenario_discs_on_paths_and_walks_are_read_and_checked():
    text = builtin_text()["crossing"]
    walk = _with_obstacle(
        text,
        "[[obstacles]]\ncenter = [10.0, -6.0]\nradius = 0.5\n"
        "[obstacles.walk]\nspeed = 0.4\nturn_rate = 0.2\nseed = 11\nheading = 1.57\n",
    )
    scenario = loads_scenario(walk)
    (disc,) = scenario.obstacles
    assert len(disc.path) == 81 and disc.center == (10.0, -6.0)
    (seen,) = scenario.planning.obstacles  # the start's prediction, not the walk
    assert not seen.path and math.hypot(*seen.velocity) == pytest.approx(0.0)
    walk_at = "center = [1.0, 1.0]\nradius = 0.5\n[obstacles.walk]\n"
    # 100,001 waypoints: refused before any is read (each was a Python tuple, and the animation
    # and the collision check walked them all).
    huge = ", ".join(f"[{i}.0, 0.0, 0.0]" for i in range(100_001))
    for table, where, message in (
        (f"radius = 0.5\npath = [{huge}]", "path", "at most 100,000 waypoints"),
        ("center = [1.0, 1.0]\nradius = 0.5\npath = [[0.0, 1.0, 1.0]]", "center", "starts where"),
        ("radius = 0.5\npath = [[1.0, 0.0, 0.0], [0.0, 1.0, 1.0]]", "path", "increase"),
        ("radius = 0.5\nvelocity = [1.0, 0.0]\npath = [[0.0, 0.0, 0.0]]", "path", "one of"),
        (walk_at + "speed = 1.0\nturn = 1.0", "walk.turn", "unknown"),
        (walk_at + "speed = 1.0\nturn_rate = 1.0\nstep = 1e-5", "walk.step", "waypoints"),
        (walk_at + "speed = -1.0\nturn_rate = 1.0", "walk.speed", "negative"),
    ):
        expected = rf"obstacles\[0\]\.{re.escape(where)}: .*{message}"
        with pytest.raises(ScenarioError, match=expected):
            loads_scenario(_with_obstacle(text, "[[obstacles]]\n" + table))
    for key, value in (("noise", "-0.1"), ("seed", "-3")):
        with pytest.raises(ScenarioError, match=rf"prediction\.{key}: must not be negative"):
            loads_scenario(text + f"\n[prediction]\n{key} = {value}\n")
    given = builtin_text()["lines_and_arcs"]
    with pytest.raises(ScenarioError, match="prediction: only for a planned leader"):
        loads_scenario(given + "\n[prediction]\nnoise = 0.1\n")


@pytest.mark.parametrize("t", [0.1, 0.2, 0.4])
def test_the_first_predictions_use_only_the_measurements_that_exist(t):
    """A walk stands where it starts before t = 0, where nothing is measured. Its first
    predictions took the centre 0.5 s before as a measurement and put the walk at
    0.4 · t / 0.5 m/s, so at 5-10 Hz the leader sped up to pass ahead of a disc that seemed
    slow. Now the velocity is the one between the first measurement and now: the walk's."""
    walk = random_walk((10.0, -8.0), 1.5, speed=0.4, turn_rate=0.3, seed=40, duration=40.0)
    disc = Disc.along(walk, 0.5)
    seen = Predictor((disc,)).predict(t, (0.0, 0.0, 0.0)).discs[0]
    np.testing.assert_allclose(seen.center, disc.center_at(t), atol=1e-12)
    assert math.hypot(*seen.velocity) == pytest.approx(0.4, rel=1e-9)
    first = Predictor((disc,)).predict(0.0, (0.0, 0.0, 0.0)).discs[0]
    assert first.velocity == (0.0, 0.0)  # one measurement: no velocity to tell
    steady = Disc((0.0, -3.0), 0.5, (0.2, 0.6))  # a constant velocity: it moved before t = 0
    np.testing.assert_allclose(
        Predictor((steady,)).predict(0.0, (0, 0)).discs[0].velocity, (0.2, 0.6)
    )
    began = Predictor((steady,), since=0.0)  # measured from t = 0 on only
    assert began.predict(0.0, (0, 0)).discs[0].velocity == (0.0, 0.0)
    np.testing.assert_allclose(began.predict(t, (0, 0)).discs[0].velocity, (0.2, 0.6))

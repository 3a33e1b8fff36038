"""The passing side chosen on merit: with a disc near, the side the warm start is on and the
other are both solved unless no plan round the other can cost less (:mod:`formation.planner.
detour`'s lower bound, checked against plans found round either side)."""

import math
from dataclasses import replace

import numpy as np
import pytest

from formation.control.model.obstacles import Disc
from formation.planner import Mesh, Planner, PlanningProblem
from formation.planner.detour import other_side_cost, shortest
from formation.planner.guess import passing
from formation.planner.passing import guessed, near_disc, solve_on_merit


def _problem(**changes):
    base = dict(
        start=(0.0, 0.0, 0.0),
        goal=(10.0, 0.0, 0.0),
        duration=20.0,
        robot_radius=0.15,
        v_max=1.0,
        w_max=2.0,
        mesh=Mesh(intervals=30),
    )
    return PlanningProblem(**(base | changes))


def test_the_passing_side_is_chosen_on_merit_not_kept_from_the_warm_start():
    """Warm starts kept the side of the first plan (at 5-10 Hz ahead of the crossing walk,
    at 2 Hz behind it, as its first biased prediction had it). With a disc near, both sides
    are solved (the warm start's and a guess round the other) and the cheaper feasible plan
    kept."""
    problem = _problem(obstacles=(Disc((5.0, 0.4), 0.5),))
    planner = Planner(problem)
    right = planner.solve(problem)
    assert right.pose_at([10.0])[0, 1] < 0  # the disc is left of the way: round its right
    left = planner.solve(problem, warm=guessed(planner, problem, right, passing(problem, 0, 1.0)))
    assert left.pose_at([10.0])[0, 1] > 0 and left.cost > right.cost
    near = near_disc(left, 0.0, problem)
    assert near is not None and near.index == 0 and near.side == 1.0
    chosen = solve_on_merit(planner, problem, left, near)
    assert chosen.side == -1.0 and chosen.solved == 2
    assert chosen.plan.pose_at([10.0])[0, 1] < 0
    assert chosen.plan.cost == pytest.approx(right.cost, rel=1e-6)
    kept = solve_on_merit(planner, problem, left, None)  # no disc near: the warm start's
    assert kept.side == 0.0 and kept.plan.pose_at([10.0])[0, 1] > 0


def test_the_other_side_is_not_solved_where_no_plan_there_can_be_cheaper():
    """Every probe of the other side was solved, though most cost more than the warm start's
    plan by more than any path round that side can (crossing_walk's seeds 3, 7 and 11: 217 of
    258 probes, each a cold solve). The bound holds for the plans found round either side,
    and where it exceeds the warm start's plan's cost the other side is left unsolved."""
    problem = _problem(obstacles=(Disc((5.0, 0.4), 0.5),))
    planner = Planner(problem)
    right = planner.solve(problem)
    left = planner.solve(problem, warm=guessed(planner, problem, right, passing(problem, 0, 1.0)))
    assert right.cost < left.cost
    assert right.cost < other_side_cost(right, problem, 0) <= left.cost
    assert other_side_cost(left, problem, 0) <= right.cost
    near = near_disc(right, 0.0, problem)
    assert near is not None and near.side == -1.0
    chosen = solve_on_merit(planner, problem, right, near)
    assert chosen.solved == 1 and chosen.side == 0.0 and chosen.rival is None
    assert chosen.plan.cost == pytest.approx(right.cost, rel=2e-5)  # WARM_TOLERANCE's


def test_the_other_sides_bound_holds_for_a_moving_disc_and_is_none_for_effort():
    """A disc crossing the way: the plans round both sides cost the same, each within the
    other's bound (the bound in the disc's frame, ``u``'s terms added). The effort cost has
    no bound (0)."""
    problem = _problem(obstacles=(Disc((5.0, -3.0), 0.5, (0.0, 0.3)),))
    planner = Planner(problem)
    one = planner.solve(problem)
    other = planner.solve(problem, warm=guessed(planner, problem, one, passing(problem, 0, 1.0)))
    assert np.sign(one.pose_at([10.0])[0, 1]) != np.sign(other.pose_at([10.0])[0, 1])
    assert 0 < other_side_cost(one, problem, 0) <= other.cost
    assert 0 < other_side_cost(other, problem, 0) <= one.cost
    assert other_side_cost(one, replace(problem, cost="effort"), 0) == 0.0


def test_the_shortest_path_round_a_disc_is_its_chord_or_tangents_and_arc():
    a, b = np.array([-2.0, 0.0]), np.array([2.0, 0.0])
    half = 2 * math.sqrt(3.0) + (math.pi - 2 * math.pi / 3)  # tangents of √3, arc of π/3
    assert shortest(a, b, 1.0, math.pi) == pytest.approx(half, rel=1e-12)
    assert shortest(a, b, 1.0, -math.pi) == pytest.approx(half, rel=1e-12)
    assert shortest(a, b, 1.0, 3 * math.pi) == pytest.approx(half + 2 * math.pi, rel=1e-12)
    near = np.array([2.0, 0.1])  # the chord clears a small disc
    assert shortest(a, near, 0.01, math.pi - math.atan2(0.1, 2.0)) == pytest.approx(
        math.dist(a, near), rel=1e-9
    )

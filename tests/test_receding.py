"""The receding-horizon leader's re-solves: a horizon that ends with a follower's place clear
of the discs, and the other side of a disc solved cold."""

import math
from dataclasses import replace

import numpy as np
import pytest

from formation.control.model.obstacles import Disc, Wall
from formation.planner import Mesh, PlanningProblem, PlanResult
from formation.planner.footprint import Footprint, FootprintPlanner, footprint_clearance
from formation.planner.guess import passing
from formation.planner.passing import guessed, near_disc, side_of, solve_on_merit
from formation.planner.receding import ARRIVAL_SLACK_S, _shifted, arriving_clear
from formation.planner.solve import PlanError
from formation.planner.solvers import CLEAR_M, INSIDE_M, Solver, Start, start_among

PLACES = Footprint(((-1.0, 0.5), (-1.0, -0.5)))


def _problem(disc: Disc, **changes: object) -> PlanningProblem:
    base = dict(
        start=(0.0, 0.0, 0.0),
        goal=(10.0, 0.0, 0.0),
        duration=20.0,
        obstacles=(disc,),
        robot_radius=0.15,
        margin=0.2,
        v_max=1.0,
        w_max=2.0,
        mesh=Mesh(intervals=30),
    )
    return PlanningProblem(**(base | changes))  # type: ignore[arg-type]


def test_a_horizon_ends_with_the_followers_places_clear_of_a_disc_not_only_the_leader():
    """crossing_walk's seed 40 at 5 Hz: 15 re-solves failed ("infeasible problem detected")
    and the leader braked to rest each time: the horizon ended once the disc had left the
    goal, with the disc still on a follower's place behind it. The horizon now ends once it
    has left the places too, and the re-solve finds a plan."""
    disc = Disc((9.0, -6.0), 0.5, (0.0, 0.4))  # up across x = 9: the places, then ahead of them
    problem = _problem(disc, duration=15.0)
    grown = problem.grown_radius(disc)
    leader_only = arriving_clear(problem)
    assert math.dist(problem.goal[:2], disc.center_at(leader_only.duration)) >= grown
    end = np.array([leader_only.duration])
    goal = np.array([problem.goal])
    assert footprint_clearance(goal, end, PLACES, leader_only) < 0  # a place is in the disc
    with pytest.raises(PlanError):
        FootprintPlanner(leader_only, footprint=PLACES).solve(leader_only)
    later = arriving_clear(problem, PLACES.places)
    assert later.duration > leader_only.duration
    assert footprint_clearance(goal, np.array([later.duration]), PLACES, later) > 0
    leaves = (6.0 + 0.5 + grown) / 0.4  # the upper place (9, 0.5), the last the disc leaves
    assert later.duration == pytest.approx(leaves + ARRIVAL_SLACK_S)
    plan = FootprintPlanner(later, footprint=PLACES).solve(later)
    t = np.linspace(0.0, plan.duration, 2001)
    assert footprint_clearance(plan.pose_at(t), t, PLACES, later) > -1e-3


def test_a_warm_start_inside_a_disc_begins_at_a_cold_barrier_not_crawling():
    """A guess round the other side has no multipliers: the warm solver, its barrier begun
    near the last optimum's, crawled from it (in crossing_walk's seed 40 at 5 Hz, before the
    footprint's rows were halved, 45 such solves took half the run's CPU time, most over
    Fatrop's 100 iterations and then Ipopt's; this is its re-solve at 9.8 s: 85 iterations,
    against 44 solved cold from the same guess), so the other side is solved
    cold. This guess passes deep inside the disc, as do the starts of re-solves whose disc's
    prediction has moved onto the plan in force: begun at a cold solve's barrier
    (:data:`~formation.planner.solvers.INSIDE_MU`), it takes no more iterations than the cold
    solve, to the same plan."""
    disc = Disc((9.587972470158357, -4.162965571893751), 0.5, (0.04573530087, 0.39699261785))
    start = (5.129687013087702, 0.5473064669955636, 0.03469164442193572)
    problem = _problem(disc, start=start, goal=(20.0, 0.0, 0.0), duration=30.2)
    problem = replace(problem, margin=1.5)
    places = Footprint(
        ((-1.0568887533689473, 0.5155013718214642), (-1.0568887533689473, -0.5155013718214642))
    )
    planner = FootprintPlanner(problem, footprint=places)
    behind = planner.solve(problem)
    path = passing(problem, 0, 1.0)
    guess = guessed(planner, problem, behind, path)
    assert planner._start(problem, guess.solution) is Start.INSIDE
    warm = planner.solve(problem, warm=guess)
    cold = planner.solve_along(problem, path)
    assert cold.solver is Solver.FATROP and warm.solver is Solver.FATROP
    assert warm.iterations <= cold.iterations
    assert warm.cost == pytest.approx(cold.cost, rel=2e-5)  # WARM_TOLERANCE's


class _Counted(FootprintPlanner):
    """A footprint planner that records which solver each of its calls ran."""

    ran: list[Solver]

    def _call(self, built, which, **arguments):  # type: ignore[no-untyped-def]
        self.ran.append(which)
        return super()._call(built, which, **arguments)


def test_a_probe_of_the_other_side_is_left_to_fatrop_alone():
    """crossing_walk's seed 0 at 1 Hz: round a disc too near to pass in front of, the guess
    failed in Fatrop and then in Ipopt, 450 Ipopt iterations on two such guesses, a fifth of
    the run's CPU time. A probe is Fatrop's alone (the warm start's solve keeps Ipopt)."""
    disc = Disc((9.53, -0.91), 0.5, (-0.12, 0.38))  # its re-solve at 18 s
    problem = _problem(disc, start=(7.17, -1.28, -0.60), goal=(20.0, 0.0, 0.0), duration=22.0)
    problem = replace(problem, margin=1.5)
    places = Footprint(((-1.057, 0.516), (-1.057, -0.516)))
    planner = _Counted(problem, footprint=places)
    planner.ran = []
    behind = planner.solve(problem)  # round the disc's back, by Fatrop
    ahead = passing(problem, 0, 1.0)
    planner.ran = []
    with pytest.raises(PlanError):
        planner.solve(problem, warm=guessed(planner, problem, behind, ahead))
    assert planner.ran == [Solver.FATROP, Solver.IPOPT]
    planner.ran = []
    with pytest.raises(PlanError):
        planner.solve_along(problem, ahead)
    assert planner.ran == [Solver.FATROP]
    assert planner.solvers == (Solver.FATROP, Solver.IPOPT)


def test_the_other_side_is_probed_from_its_last_plan_not_from_a_guess_again():
    """crossing_turn: both sides of the crossing disc were solved every second, the other one
    cold from a guess each time (45–124 Fatrop iterations, more than the re-solve kept). A
    second later the plan found there at the last probe, shifted, is a start near its new
    optimum: the probe from it reaches the plan the cold probe finds, in fewer iterations."""
    problem = _problem(Disc((5.0, 0.4), 0.5, (0.0, -0.02)))
    planner = FootprintPlanner(problem, footprint=PLACES)
    right = planner.solve(problem)
    left = planner.solve_along(problem, passing(problem, 0, 1.0))
    assert left.pose_at([10.0])[0, 1] > 0 > right.pose_at([10.0])[0, 1]
    pose = right.pose_at([1.0])[0]
    moved = tuple(o.at(1.0) for o in problem.obstacles)
    later = replace(
        problem, start=tuple(map(float, pose)), duration=problem.duration - 1.0, obstacles=moved
    )
    near = near_disc(right, 1.0, later)
    assert near is not None and near.side == -1.0
    cold = planner.solve_along(later, passing(later, 0, 1.0))
    chosen = solve_on_merit(
        planner,
        later,
        _shifted(planner, right, 1.0, later),
        near,
        _shifted(planner, left, 1.0, later),
    )
    assert chosen.side == 0.0 and chosen.rival is not None
    assert chosen.rival.cost == pytest.approx(cold.cost, rel=2e-5)  # WARM_TOLERANCE's
    assert chosen.rival.iterations < 0.75 * cold.iterations


def _warm_and_cold(disc: Disc) -> tuple[PlanResult, PlanResult]:
    """A 20 m plan among ``disc`` re-solved 0.5 s in, from its shifted plan and cold."""
    problem = _problem(disc, goal=(20.0, 0.0, 0.0), duration=30.0)
    planner = FootprintPlanner(problem, footprint=PLACES)
    first = planner.solve(problem)
    pose = first.pose_at([0.5])[0]
    later = replace(
        problem,
        start=tuple(map(float, pose)),
        duration=problem.duration - 0.5,
        obstacles=tuple(o.at(0.5) for o in problem.obstacles),
    )
    return planner.solve(later, warm=_shifted(planner, first, 0.5, later)), planner.solve(later)


def test_a_warm_start_clear_of_the_discs_begins_at_a_small_barrier():
    """crossing_turn's re-solves on its straight runs, far from the disc, took 5 Fatrop
    iterations from the shifted plan (Fatrop reads no multipliers from CasADi, and its
    barrier began at 1e-5); begun at 1e-7 where the start is clear of every disc, 3, to the
    plan the cold solve finds."""
    warm, cold = _warm_and_cold(Disc((5.0, 6.0), 0.5, (0.0, 0.02)))
    assert warm.iterations <= 3
    assert warm.cost == pytest.approx(cold.cost, rel=1e-7)


def test_a_warm_start_passing_a_disc_within_a_metre_but_clear_begins_at_a_small_barrier():
    """crossing_turn's re-solves past its disc, the disc behind but within a metre of the
    shifted plan's nodes, took 5 Fatrop iterations from the barrier of a start near a disc; a
    start whose leader and places keep :data:`CLEAR_M` beyond every disc at each position
    takes 3, to the plan the cold solve finds."""
    disc = Disc((5.0, 1.7), 0.5, (0.0, 0.02))  # 0.85 m beyond the leader, 0.35 m the places
    warm, cold = _warm_and_cold(disc)
    assert warm.iterations <= 3
    assert warm.cost == pytest.approx(cold.cost, rel=1e-7)


def test_a_start_is_clear_only_if_every_place_keeps_clear_of_the_discs():
    """The leader far from a disc, a place within :data:`CLEAR_M` of it: not clear."""
    problem = _problem(Disc((5.0, 2.0), 0.5))
    grown = problem.grown_radius(problem.obstacles[0])
    times = np.linspace(0.0, problem.duration, 11)
    poses = np.column_stack([np.linspace(0.0, 10.0, 11), np.zeros(11), np.zeros(11)])
    place = (0.0, 2.0 - grown - 0.5 * CLEAR_M)
    assert start_among(problem, poses, times) is Start.CLEAR
    assert start_among(problem, poses, times, (place,)) is not Start.CLEAR
    assert start_among(problem, poses, times, ((0.0, -place[1]),)) is Start.CLEAR


def test_a_start_reaching_into_a_disc_by_inside_m_is_inside():
    """A start whose leader or a place reaches :data:`INSIDE_M` into a grown disc is inside
    it; one less deep is near it, as is any with walls."""
    problem = _problem(Disc((5.0, 2.0), 0.5))
    grown = problem.grown_radius(problem.obstacles[0])
    times = np.linspace(0.0, problem.duration, 11)
    poses = np.column_stack([np.linspace(0.0, 10.0, 11), np.zeros(11), np.zeros(11)])
    deep, shallow = (0.0, 2.0 - grown + 1.01 * INSIDE_M), (0.0, 2.0 - grown + 0.99 * INSIDE_M)
    assert start_among(problem, poses, times) is Start.CLEAR
    assert start_among(problem, poses, times, (deep,)) is Start.INSIDE
    assert start_among(problem, poses, times, (shallow,)) is Start.NEAR
    walled = replace(problem, walls=(Wall((5.0, -5.0), (1.0, 1.0), 0.0),))
    assert start_among(walled, poses, times, (deep,)) is Start.NEAR


def test_a_probe_of_the_other_side_converges_where_it_crawled_at_the_default_tolerance():
    """A probe from a guess is a re-solve, checked after it as every plan is: solved to
    Fatrop's default tolerance (1e-8), this one of crossing_walk's (seed 0 at 5 Hz, 3.4 s)
    crawled at its optimum to the iteration cap and the side went unsolved; to a re-solve's
    (:data:`~formation.planner.solvers.WARM_TOLERANCE`) it converges round that side."""
    velocity = (-0.060380919120273546, 0.3954164192420322)
    disc = Disc((10.129282272882454, -5.82081894049751), 0.5, velocity)
    start = (2.4366468173377527, -0.22454675406602423, -0.16820755389118913)
    problem = _problem(disc, start=start, goal=(20.0, 0.0, 0.0), duration=34.5)
    problem = replace(problem, margin=1.5)
    places = Footprint(
        ((-1.0568887533689473, 0.5155013718214642), (-1.0568887533689473, -0.5155013718214642))
    )
    planner = FootprintPlanner(problem, footprint=places)
    path = np.array([start[:2], (9.260969517737392, 2.4262790720597955), (20.0, 0.0)])
    probe = planner.solve_along(problem, path)
    assert probe.solver is Solver.FATROP and probe.iterations < 50
    assert side_of(probe, problem, 0) == 1.0

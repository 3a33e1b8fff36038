"""The leader planner against known optima, on mesh refinement, around obstacles and failing."""

import math
from dataclasses import replace

import numpy as np
import pytest

from formation.control import Disc, Follower, Formation, LPsiLaw, simulate
from formation.planner import Mesh, PlanError, Planner, PlanningProblem, Solver, plan
from formation.planner.collocation import lagrange_basis


@pytest.mark.parametrize("points", ["legendre", "radau"])
def test_straight_line_is_the_velocity_optimum(points):
    """No obstacles, fixed time: v = L / T constant, ω = 0, cost L² / T."""
    result = plan(
        PlanningProblem(
            (1.0, 2.0, 0.5),
            (1.0 + 8 * math.cos(0.5), 2.0 + 8 * math.sin(0.5), 0.5),
            10.0,
            mesh=Mesh(20, 3, points),
        )
    )
    assert result.status == "solve succeeded"
    assert result.cost == pytest.approx(64 / 10, rel=1e-8)
    np.testing.assert_allclose(result.input_nodes[..., 0], 0.8, atol=1e-7)
    np.testing.assert_allclose(result.input_nodes[..., 1], 0.0, atol=1e-7)
    np.testing.assert_allclose(
        result.velocity_at(np.linspace(0, 10, 37)), [[0.8, 0.0]] * 37, atol=1e-7
    )


def test_straight_line_is_the_effort_optimum():
    """Rest to rest in fixed time: the cubic, a = 6L/T² (1 − 2t/T), cost 12 L² / T³."""
    length, horizon = 8.0, 10.0
    result = plan(PlanningProblem((0, 0, 0), (length, 0, 0), horizon, cost="effort", mesh=Mesh(20)))
    assert result.cost == pytest.approx(12 * length**2 / horizon**3, rel=1e-7)
    t = np.linspace(0, horizon, 41)
    speed = 6 * length / horizon**2 * (t - t**2 / horizon)
    np.testing.assert_allclose(result.velocity_at(t)[:, 0], speed, atol=1e-7)


def test_free_time_balances_cost_and_time():
    """min L²/T + w T: T* = L / √w, cost 2 L √w."""
    length, weight = 6.0, 0.5625
    result = plan(
        PlanningProblem((0, 0, 0), (length, 0, 0), 4.0, free_time=True, time_weight=weight)
    )
    assert result.duration == pytest.approx(length / math.sqrt(weight), rel=1e-6)
    assert result.cost == pytest.approx(2 * length * math.sqrt(weight), rel=1e-8)


@pytest.mark.parametrize(
    ("points", "meshes", "order"), [("legendre", (4, 8, 16), 5.5), ("radau", (8, 16, 32), 4.8)]
)
def test_cost_converges_at_the_collocation_order(points, meshes, order):
    """On a curved manoeuvre the cost error falls as h^(2d) (Gauss–Legendre) and h^(2d−1)
    (Radau) for degree d = 3."""

    def cost(n):
        return plan(PlanningProblem((0, 0, 0), (4, 2, 0.5), 6.0, mesh=Mesh(n, 3, points))).cost

    reference = cost(128)
    errors = [abs(cost(n) - reference) for n in meshes]
    orders = [math.log2(errors[i] / errors[i + 1]) for i in range(2)]
    assert min(orders) > order, orders


def test_parallel_displacement_of_4_m():
    """The paper's Fig. 4: the leader displaced 4 m sideways, heading kept, driving forwards."""
    problem = PlanningProblem((0, 0, 0), (8, 4, 0), 12.0, v_max=1.5, w_max=2.0)
    result = plan(problem)
    assert result.status == "solve succeeded"
    np.testing.assert_allclose(result.state[-1], [8, 4, 0], atol=1e-9)
    assert result.velocity[:, 0].min() >= -1e-9
    assert np.abs(result.velocity[:, 1]).max() > 0.1


def _random_field(seed: int, count: int):
    rng = np.random.default_rng(seed)
    discs: list[Disc] = []
    while len(discs) < count:
        centre = (rng.uniform(1.5, 8.5), rng.uniform(-2.5, 2.5))
        radius = rng.uniform(0.3, 0.8)
        clear = all(math.dist(centre, d.center) > radius + d.radius + 1.0 for d in discs)
        if (
            clear
            and math.dist(centre, (0, 0)) > radius + 0.6
            and math.dist(centre, (10, 0)) > radius + 0.6
        ):
            discs.append(Disc(centre, radius))
    return tuple(discs)


@pytest.mark.parametrize("seed", range(6))
def test_dense_path_clears_random_disc_fields(seed):
    """Discs spaced so that a path exists: the plan's interpolated path clears every grown disc,
    checked here independently on a finer grid than the planner's."""
    problem = PlanningProblem(
        (0, 0, 0),
        (10, 0, 0),
        12.0,
        _random_field(seed, 5),
        robot_radius=0.2,
        margin=0.05,
        v_max=2.0,
        w_max=2.5,
        mesh=Mesh(40),
    )
    result = plan(problem)
    assert result.clearance is not None and result.clearance >= 0
    xy = result.pose_at(np.linspace(0, result.duration, 20_001))[:, :2]
    for disc in problem.obstacles:
        gap = np.linalg.norm(xy - disc.center, axis=1) - problem.grown_radius(disc)
        assert gap.min() > -1e-6


def test_collocation_points_alone_would_cut_the_corner():
    """Solved with the disc constraints at the collocation points only, the path dips into the
    grown disc between them; the planner's dense check and tightening keep it out."""
    problem = PlanningProblem(
        (0, 0, 0), (8, 0, 0), 10.0, (Disc((4, 0.1), 1.0),), 0.3, mesh=Mesh(10)
    )
    planner = Planner(problem)
    tr = planner.transcription
    lbx, ubx = tr.bounds(problem)
    lbg, ubg = tr.constraint_bounds(problem)
    p = tr.params(problem)
    solver = planner._solver(planner.solvers[0], warm=False).solver
    raw = solver(x0=planner._guess(problem)[0], lbx=lbx, ubx=ubx, lbg=lbg, ubg=ubg, p=p)
    w = np.asarray(raw["x"]).ravel()
    nodes = np.concatenate([w[tr.node_index][:-1, None], tr.point_values(w, p)], axis=1)
    dense = np.einsum("mj,kjx->kmx", lagrange_basis(tr.scheme.tau, np.linspace(0, 1, 200)), nodes)
    gap = np.linalg.norm(dense[..., :2] - [4, 0.1], axis=-1) - 1.3
    assert gap.min() < -1e-4
    result = planner.solve(problem)
    xy = result.pose_at(np.linspace(0, 10, 20_001))[:, :2]
    assert (np.linalg.norm(xy - [4, 0.1], axis=1) - 1.3).min() > -1e-6


def test_ring_of_discs_has_no_plan():
    ring = tuple(
        Disc((6 + 2 * math.cos(a), 2 * math.sin(a)), 0.7)
        for a in np.linspace(0, 2 * math.pi, 12, endpoint=False)
    )
    with pytest.raises(PlanError) as caught:
        plan(
            PlanningProblem(
                (0, 0, 0), (6, 0, 0), 10.0, ring, 0.2, v_max=2.0, w_max=2.0, mesh=Mesh(30)
            )
        )
    assert caught.value.status
    assert caught.value.hint


@pytest.mark.parametrize(
    ("problem", "words"),
    [
        (
            PlanningProblem((0, 0, 0), (4, 0, 0), 5.0, (Disc((4.2, 0), 0.5),), 0.1),
            "goal (4, 0) lies inside obstacle 0",
        ),
        (
            PlanningProblem((0, 0, 0), (4, 0, 0), 5.0, (Disc((0, 0.3), 0.5),), 0.1),
            "start (0, 0) lies inside",
        ),
        (PlanningProblem((0, 0, 0), (8, 0, 0), 5.0, v_max=1.0), "bounds too tight"),
    ],
)
def test_cheap_impossibilities_are_caught_before_solving(problem, words):
    with pytest.raises(PlanError, match=words.replace("(", r"\(").replace(")", r"\)")):
        plan(problem)


def test_warm_start_after_a_moved_obstacle():
    def problem(dx):
        return PlanningProblem(
            (0, 0, 0),
            (8, 0, 0),
            10.0,
            (Disc((4 + dx, 0.1), 1.0),),
            0.3,
            v_min=-1.5,
            v_max=1.5,
            w_max=2.0,
        )

    planner = Planner(problem(0.0))
    first = planner.solve(problem(0.0))
    warm = planner.solve(problem(0.05), warm=first)
    cold = planner.solve(problem(0.05))
    # To the warm solve's tolerance (solvers.WARM_TOLERANCE): 5.8e-6 and 1.2 mm measured.
    assert warm.cost == pytest.approx(cold.cost, rel=2e-5)
    np.testing.assert_allclose(warm.state, cold.state, atol=2e-3)
    assert warm.iterations < cold.iterations


def test_structure_mismatch_is_refused():
    planner = Planner(PlanningProblem((0, 0, 0), (1, 0, 0), 1.0))
    with pytest.raises(ValueError, match="structure"):
        planner.solve(PlanningProblem((0, 0, 0), (1, 0, 0), 1.0, mesh=Mesh(10)))


def test_rollout_of_the_plan_ends_at_the_goal():
    """The leader driven by the plan's interpolated velocities ends at the goal, its followers
    in formation."""
    problem = PlanningProblem(
        (0, 0, 0), (8, 0, 0), 10.0, (Disc((4, 0.1), 1.0),), 0.3, v_max=1.5, w_max=2.0
    )
    result = plan(problem)
    formation = Formation("L", (Follower("F", LPsiLaw("L", 1.0, math.pi)),), 0.1)
    trajectory = simulate(formation, result, [[0, 0, 0], [-1.1, 0, 0]], 0.01, 1000)
    np.testing.assert_allclose(trajectory.pose[-1, 0], [8, 0, 0], atol=1e-4)
    np.testing.assert_allclose(
        trajectory.pose[::50, 0], result.pose_at(trajectory.t[::50]), atol=1e-4
    )


def test_the_clearance_is_the_exact_minimum_of_the_planned_polynomials():
    """Against 100,000 samples of the same polynomials: never above them, and within what
    sampling can resolve; on a coarse mesh sampling at 16 points an interval overstates it."""
    from formation.control.model.obstacles import Wall
    from formation.planner.clearance import monomials, point_distance, wall_distance

    disc = Disc((4.0, 0.1), 1.0)
    wall = Wall((1.5, 0.75), (1.2, 0.3), 0.3)
    problem = PlanningProblem(
        (0, 0, 0), (8, 0, 0), 10.0, obstacles=(disc,), walls=(wall,), robot_radius=0.3,
        mesh=Mesh(intervals=12),
    )  # fmt: skip
    result = plan(problem)
    path = monomials(result.tau, result.state_nodes[:, :, :2])
    dense = result.pose_at(np.linspace(0.0, result.duration, 100_001))[:, :2]
    sampled_disc = np.linalg.norm(dense - np.asarray(disc.center), axis=1).min()
    exact_disc = point_distance(path, np.asarray(disc.center))
    assert exact_disc <= sampled_disc + 1e-12 and sampled_disc - exact_disc < 1e-7
    sampled_wall = wall.distance(dense).min()
    exact_wall = wall_distance(path, wall)
    assert exact_wall <= sampled_wall + 1e-12 and sampled_wall - exact_wall < 1e-7
    grown = min(exact_disc - problem.grown_radius(disc), exact_wall - problem.wall_clearance)
    assert abs(result.clearance - grown) < 1e-12 and result.clearance >= -1e-7
    coarse = result.pose_at(np.linspace(0.0, result.duration, 12 * 16 + 1))[:, :2]
    assert np.linalg.norm(coarse - np.asarray(disc.center), axis=1).min() >= exact_disc


def test_the_guess_finds_the_way_through_a_bent_corridor():
    """Bending round one corner at a time led the guess west, away from an L-shaped corridor,
    and the plan from it looped; the shortest route through the walls' corners leads through
    the corridor, and so does the plan."""
    from formation.control.model.obstacles import Wall
    from formation.planner.guess import visibility_path

    quarter = math.pi / 2
    walls = (
        Wall((18.3375, -0.525), (4.675, 0.3)),
        Wall((20.525, 6.6625), (14.675, 0.3), quarter),
        Wall((2.3125, 0.525), (34.625, 0.3)),
        Wall((19.475, 7.1875), (13.625, 0.3), quarter),
    )
    problem = PlanningProblem(
        start=(0.0, -1.5, 0.0),
        goal=(20.0, 22.0, quarter),
        duration=130.0,
        walls=walls,
        robot_radius=0.15,
        v_max=1.5,
        w_max=3.0,
        mesh=Mesh(intervals=60),
    )
    route = np.array(visibility_path(problem))
    assert len(route) >= 3 and np.abs(route[1:-1, 0] - 19.5).max() < 1.0
    result = Planner(problem).solve()
    assert result.clearance is not None and result.clearance > -1e-7
    t = np.linspace(0.0, result.duration, 4001)
    pose = result.pose_at(t)
    heading = np.unwrap(pose[:, 2])
    assert heading.max() - heading.min() < math.pi  # no loop
    on_leg = np.abs(pose[:, 1] - 7.0) < 0.2
    assert on_leg.any() and np.abs(pose[on_leg, 0] - 20.0).max() < 0.375


def test_planners_of_one_structure_share_one_build():
    """plan() built the NLP and its solver again on every call (0.15 s for 50 intervals);
    planners of one structure now share them, and each plan is still its own problem's."""
    first = PlanningProblem((0, 0, 0), (8, 0, 0), 10.0, (Disc((4, 0.1), 1.0),), 0.3, mesh=Mesh(12))
    other = replace(first, goal=(7.0, 0.5, 0.0), obstacles=(Disc((3.5, -0.2), 0.8),))
    a, b = Planner(first), Planner(other)
    assert a.transcription is b.transcription
    assert a._solver(Solver.FATROP, warm=False) is b._solver(Solver.FATROP, warm=False)
    alone = plan(other)
    assert alone.cost == pytest.approx(b.solve().cost, rel=1e-12)
    assert a.solve().cost != pytest.approx(alone.cost, rel=1e-3)


def test_a_shared_solver_stays_quiet_after_a_planner_that_logs(capfd):
    """Fatrop prints at the level of the solver that last ran for the first time: after a
    planner reporting progress (whose Fatrop logs) had solved, a shared solver printed its
    whole log to stdout, into ``--json`` output."""
    problem = PlanningProblem((0, 0, 0), (6, 0, 0), 8.0, (Disc((3, 0.1), 0.8),), 0.2, mesh=Mesh(9))
    Planner(problem).solve()
    Planner(problem, progress=lambda _: None).solve()
    capfd.readouterr()
    Planner(problem).solve()
    assert capfd.readouterr().out == ""


def test_the_nearest_approach_skips_only_intervals_that_cannot_be_nearer():
    """point_distance finds roots only on the intervals whose Bernstein bound could beat the
    nearest end: on random paths and moving points it equals the search of every interval."""
    from formation.planner import clearance

    rng = np.random.default_rng(3)
    tau = np.array([0.0, 0.11, 0.5, 0.89])
    for trial in range(300):
        nodes = np.cumsum(rng.normal(size=(int(rng.integers(1, 40)), 4, 2)) * 0.3, axis=0)
        path = clearance.monomials(tau, nodes)
        point, velocity = rng.normal(size=2) * 2, rng.normal(size=2) * 0.3 * (trial % 2)
        found = clearance.point_distance(path, point, velocity, 0.2)
        start = np.arange(len(path)) * 0.2
        dx, dy = path[..., 0].copy(), path[..., 1].copy()
        dx[:, -1] -= point[0] + velocity[0] * start
        dy[:, -1] -= point[1] + velocity[1] * start
        dx[:, -2] -= velocity[0] * 0.2
        dy[:, -2] -= velocity[1] * 0.2
        squared = clearance._squares(dx) + clearance._squares(dy)
        every = np.sqrt(max(float(clearance.least_on_interval(squared).min()), 0.0))
        assert found == every

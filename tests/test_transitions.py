"""Walls and graph transitions: the planner around walls (exact clearance on the dense path),
FCL against the walls' geometry, transition orders through valid and sensed graphs, refusals,
and the corridor scenario clean."""

import json
import math

import fcl
import networkx as nx
import numpy as np
import pytest

from formation.control import Follower, Formation, LLaw, LPsiLaw
from formation.control.analysis.collision import check_collisions
from formation.control.events.ordering import nominal_poses, plan_order, with_law
from formation.control.events.transitions import Transition, check_transition
from formation.control.model.graph import FormationError
from formation.control.model.obstacles import Wall
from formation.planner import Mesh, PlanError, Planner, PlanningProblem
from formation.scenarios import load_scenario, loads_scenario
from formation.scenarios.cli import main
from formation.scenarios.jobs.pipeline import run
from formation.scenarios.spec.load import read_scenario_text

RNG = np.random.default_rng(5)
pytestmark = pytest.mark.xdist_group("corridor_bend")  # its runs share one plan (conftest)


def test_wall_distance_matches_fcl():
    wall = Wall((1.0, -0.5), (2.0, 0.4), 0.7)
    box = fcl.CollisionObject(
        fcl.Box(2.0, 0.4, 1.0),
        fcl.Transform(
            np.array(
                [[math.cos(0.7), -math.sin(0.7), 0], [math.sin(0.7), math.cos(0.7), 0], [0, 0, 1]]
            ),
            np.array([1.0, -0.5, 0.0]),
        ),
    )
    ball = fcl.CollisionObject(fcl.Sphere(1e-9))
    points = RNG.uniform(-3, 3, (200, 2))
    ours = wall.distance(points)
    outside = ours > 1e-3
    for p, d in zip(points[outside], ours[outside], strict=True):
        ball.setTranslation(np.array([*p, 0.0]))
        assert fcl.distance(
            box, ball, fcl.DistanceRequest(), fcl.DistanceResult()
        ) == pytest.approx(d, abs=1e-6)
    inside = wall.distance(wall.corners().mean(axis=0))
    assert inside == pytest.approx(-0.2)


def _crossing(walls, **kw):
    return PlanningProblem(
        start=(0.0, 0.0, 0.0),
        goal=(8.0, 0.0, 0.0),
        duration=12.0,
        robot_radius=0.3,
        v_max=1.5,
        w_max=2.0,
        walls=walls,
        mesh=Mesh(40),
        **kw,
    )


@pytest.mark.parametrize("angle", [0.0, 0.3, -0.5])
def test_the_planned_path_keeps_clear_of_a_wall_across_it(angle):
    wall = Wall((4.0, 0.2), (0.4, 3.0), angle)
    problem = _crossing((wall,))
    result = Planner(problem).solve(problem)
    assert result.clearance is not None and result.clearance >= 0
    dense = result.pose_at(np.linspace(0.0, result.duration, 5000))[:, :2]
    assert wall.distance(dense).min() >= 0.3 - 1e-6
    assert np.allclose(result.state[-1, :3], [8, 0, 0], atol=1e-6)


def test_a_corridor_too_narrow_is_exit_3_and_a_start_in_a_wall_is_caught_early():
    # Walls from y = -20 to 20 with a 0.4 m gap: a robot 0.6 m wide cannot pass.
    walls = (Wall((4.0, 10.2), (0.4, 20.0)), Wall((4.0, -10.2), (0.4, 20.0)))
    with pytest.raises(PlanError):
        Planner(_crossing(walls)).solve(_crossing(walls))
    inside = (Wall((0.1, 0.0), (0.4, 3.0)),)
    with pytest.raises(PlanError, match="within reach of wall 0"):
        Planner(_crossing(inside)).solve(_crossing(inside))


def test_check_collisions_sees_walls():
    from formation.control.engine.trajectory import Trajectory

    xs = np.linspace(0.0, 2.0, 21)
    pose = np.stack([np.stack([xs, np.zeros_like(xs), np.zeros_like(xs)], axis=1)], axis=1)
    trajectory = Trajectory(
        t=xs, pose=pose, control=np.zeros((21, 1, 2)), sin_gap=np.full((21, 1), np.nan),
        mode=np.zeros((21, 1), dtype=np.int64), obstacle=np.full((21, 1), -1), names=("A",),
    )  # fmt: skip
    wall = Wall((1.0, 0.5), (0.5, 0.2))
    report = check_collisions(trajectory, 0.45, (), (wall,))
    assert report.clearance.robot_obstacle == pytest.approx(0.4 - 0.45, abs=1e-6)
    assert [c.b for c in report.contacts] == ["wall 0"]
    clear = check_collisions(trajectory, 0.35, (), (wall,))
    assert clear.clearance.robot_obstacle == pytest.approx(0.05, abs=1e-6) and not clear.contacts


TRIANGLE = load_scenario("corridor").formation
FILE = load_scenario("corridor").transitions[0]


def _triangle_poses():
    lead = np.array([0.0, 0.0, 0.0])
    shapes = {f.name: np.asarray(f.law.desired) for f in TRIANGLE.followers}
    places = nominal_poses(TRIANGLE, shapes, lead, {"R5": -1.0})
    return np.array([places[n] for n in TRIANGLE.names])


def _valid(formation: Formation) -> None:
    graph = formation.graph
    assert nx.is_directed_acyclic_graph(graph)
    assert [n for n in graph if graph.in_degree(n) == 0] == [formation.leader]
    assert all(graph.in_degree(n) in (1, 2) for n in graph if n != formation.leader)


def test_every_intermediate_graph_is_valid_and_sensed():
    pose = _triangle_poses()
    order = [move.target for move in plan_order(TRIANGLE, FILE.targets, pose, 0.15, 3.0)]
    assert sorted(t.name for t in order) == sorted(t.name for t in FILE.targets)
    current = TRIANGLE
    for target in order:
        current = with_law(current, target)
        _valid(current)
    assert {f.name: f.law.leaders for f in current.followers} == {
        "R2": ("R1",), "R3": ("R2",), "R4": ("R3",), "R5": ("R4",), "R6": ("R5",)
    }  # fmt: skip
    with pytest.raises(FormationError, match="cannot sense"):
        plan_order(TRIANGLE, FILE.targets, pose, 0.15, 0.5)


def test_a_transition_into_a_cycle_is_refused():
    formation = Formation(
        "L", (Follower("A", LPsiLaw("L", 1.0, 3.0)), Follower("B", LPsiLaw("A", 1.0, 3.0))), 0.2
    )
    swap = Transition(
        (Follower("A", LPsiLaw("B", 1.0, 3.0)), Follower("B", LPsiLaw("A", 1.0, 3.0))), 2.0, 1.0
    )
    with pytest.raises(FormationError, match="no order"):
        check_transition(formation, swap)
    # Swapped in the right order the same pair is fine: B first, then A.
    fine = Transition(
        (Follower("A", LPsiLaw("B", 1.0, 3.0)), Follower("B", LPsiLaw("L", 1.0, 3.0))), 2.0, 1.0
    )
    assert {f.name: f.law.leaders for f in check_transition(formation, fine).followers} == {
        "A": ("B",), "B": ("L",)
    }  # fmt: skip


def test_the_corridor_runs_clean_in_single_file():
    result = run(load_scenario("corridor"))
    summary = result.summary
    assert summary.collisions == 0
    assert summary.min_clearance.robot_obstacle > 0.2
    assert summary.min_clearance.between_samples > 0
    assert summary.final_shape_error < 1e-2
    changed = [s for s in summary.switches if s.leaders is not None]
    assert len(changed) == 10
    # Inside the corridor every robot follows the one ahead.
    trajectory = result.trajectory
    inside = (trajectory.pose[:, :, 0] > 16.0) & (trajectory.pose[:, :, 0] < 20.0)
    assert np.abs(trajectory.pose[:, :, 1][inside]).max() < 0.375 - 0.15
    middle = next(p for p in result.phases if p.start <= 4000 <= p.stop).formation
    assert [f.law.leaders[0] for f in middle.followers] == ["R1", "R2", "R3", "R4", "R5"]
    assert all(isinstance(f.law, LPsiLaw) for f in middle.followers)
    last = result.phases[-1].formation
    assert isinstance(last.followers[3].law, LLaw)


def test_the_bent_corridor_is_planned_through_and_turned_in_single_file():
    """The leader's path goes through the L (not round it: the guess used to find no corner
    inside a corridor this narrow), pressed against the grown walls; inside, R3 follows R2
    and the followers keep clear of the walls by switching round them at the bend."""
    result = run(load_scenario("corridor_bend"))
    summary = result.summary
    assert summary.collisions == 0 and summary.final_shape_error < 1e-2
    assert summary.plan is not None and abs(summary.plan.clearance) < 5e-3  # walls active
    pose = result.trajectory.pose
    east = (pose[:, 0, 0] > 8.5) & (pose[:, 0, 0] < 12.5)
    north = (pose[:, 0, 1] > 1.0) & (pose[:, 0, 1] < 7.5)
    assert east.sum() > 500 and np.abs(pose[east, 0, 1]).max() <= 0.6 - 0.4 + 1e-3
    assert north.sum() > 500 and np.abs(pose[north, 0, 0] - 13.6).max() <= 0.2 + 1e-3
    middle = next(p for p in result.phases if p.start <= 3700 <= p.stop).formation
    assert [f.law.leaders[0] for f in middle.followers] == ["R1", "R2"]
    at_bend = [s for s in summary.switches if s.leaders is None]
    assert {s.robot for s in at_bend} == {"R3"} and 30.0 < at_bend[0].t < 45.0
    assert summary.min_clearance.robot_obstacle > 0.1


def test_without_switching_the_bent_corridor_s_tail_touches_the_outer_wall():
    text, _ = read_scenario_text("corridor_bend")
    start, stop = text.index("[switching]"), text.index("# The inner side")
    # The safety filter off too: on, it keeps R3 off the wall (tests/test_barrier_scenario.py).
    off = "\n[safety_filter]\nenabled = false\n"
    result = run(loads_scenario(text[:start] + text[stop:] + off, "no_switching.toml"))
    assert result.summary.collisions > 0
    touching = {c.a for c in result.summary.contacts} | {c.b for c in result.summary.contacts}
    assert "R3" in touching


def _bend_in(over: float) -> str:
    """corridor_bend with every step of both its transitions asked to take ``over`` s."""
    text, _ = read_scenario_text("corridor_bend")
    text = text.replace(
        "[[transitions.followers]]", f"over = {over}\n\n[[transitions.followers]]", 1
    )
    at = text.index("region = [-100.0")
    return text[:at] + f"over = {over}\n" + text[at:]


def test_paced_is_the_smooth_step_peak_held_to_a_fraction_of_the_leaders_speed():
    from formation.control.events import pacing

    assert pacing.paced(0.9, 0.45) == pytest.approx(1.5 * 0.9 / (pacing.RELATIVE_SPEED * 0.45))
    stopped = pacing.paced(0.9, 0.0)  # a leader at rest: a finite pace
    assert stopped == pacing.paced(0.9, pacing.SPEED_FLOOR)
    assert pacing.paced(0.0, 0.45) == 0.0


def test_a_transition_too_fast_for_the_leader_is_lengthened_with_a_warning(tmp_path, capsys):
    """Asked to change in 1.5 s, R3 spun a full turn (7.8 rad) and reversed at 0.1 m/s for
    0.6 s; lengthened so no place moves faster than 3/4 of the leader's speed, it drives."""
    path = tmp_path / "fast.toml"
    path.write_text(_bend_in(1.5))
    assert main(["run", str(path), "--out", str(tmp_path / "o"), "--no-plots"]) == 0
    warned = [line for line in capsys.readouterr().err.splitlines() if "warning: R3" in line]
    assert len(warned) == 2 and all("not 1.5 s" in line for line in warned)
    summary = json.loads((tmp_path / "o" / "summary.json").read_text())
    over = {(s["robot"], round(s["t"])): s["over"] for s in summary["switches"] if s["leaders"]}
    assert min(over.values()) > 1.5 and over[("R3", 6)] > 6.0
    r3 = summary["motion"]["R3"]
    assert r3["max_heading_offset"] < 2.0 and r3["reverse_s"] == 0.0
    assert summary["collisions"] == 0 and summary["final_shape_error"] < 1e-2


def test_unpaced_the_fast_transition_turns_a_follower_round(monkeypatch):
    from formation.control.events import pacing

    monkeypatch.setattr(pacing, "RELATIVE_SPEED", 1e9)
    summary = run(loads_scenario(_bend_in(1.5), "fast.toml")).summary
    assert {s.over for s in summary.switches if s.leaders} == {1.5}
    assert summary.motion["R3"].max_heading_offset > 6.0


def _drive(pose, command, h):
    """A unicycle pose ``h`` seconds on at constant ``command``, to second order in h."""
    v, w = command
    mid = pose[2] + w * h / 2
    return np.array(
        [pose[0] + v * h * math.cos(mid), pose[1] + v * h * math.sin(mid), pose[2] + w * h]
    )


@pytest.mark.parametrize("law", [LPsiLaw("A", 1.0, 2.5), LLaw(("A", "B"), (1.0, 1.2))])
def test_shape_rate_is_the_derivative_of_the_shape(law):
    from formation.control.events.ordering import current_shape, shape_rate

    rng = np.random.default_rng(3)
    for _ in range(20):
        poses = {n: np.array([*rng.uniform(-2, 2, 2), rng.uniform(-3, 3)]) for n in "ABF"}
        velocities = {n: np.array([rng.uniform(-1, 1), rng.uniform(-2, 2)]) for n in "ABF"}
        h = 1e-5
        ahead = {n: _drive(poses[n], velocities[n], h) for n in poses}
        behind = {n: _drive(poses[n], velocities[n], -h) for n in poses}
        moved = current_shape(law, ahead["F"], ahead, 0.2) - current_shape(
            law, behind["F"], behind, 0.2
        )
        if isinstance(law, LPsiLaw):
            moved[1] = (moved[1] + math.pi) % (2 * math.pi) - math.pi
        rate = shape_rate(law, poses["F"], velocities["F"], poses, velocities, 0.2)
        assert np.allclose(rate, moved / (2 * h), rtol=1e-5, atol=1e-6)


def test_a_follower_changing_leader_keeps_its_command():
    """Each transition step starts from the shape rate the follower has: its command is
    continuous at the switch (it jumped by up to 1.84 rad/s in corridor_bend, and by up to
    0.79 in corridor, where each follower behind amplified it up to saturation)."""
    result = run(load_scenario("corridor_bend"))
    control, names = result.trajectory.control, result.trajectory.names
    steps = [
        (round(s.t / 0.01), names.index(s.robot)) for s in result.summary.switches if s.leaders
    ]
    assert len(steps) == 4
    jumps = [np.abs(control[k, j] - control[k - 1, j]).max() for k, j in steps]
    assert max(jumps) < 0.02, jumps


def _corridor(old: str, new: str) -> str:
    text, _ = read_scenario_text("corridor")
    assert old in text
    return text.replace(old, new, 1)


@pytest.mark.parametrize(
    ("old", "new", "key", "words"),
    [
        ("size = [4.0, 0.3]", "size = [4.0, -0.3]", "walls[0].size", "width must be positive"),
        ("region = [0.5, -10.0, 100.0, 10.0]", "at = 1.0\nregion = [0.5, -10.0, 100.0, 10.0]",
         "transitions[0]", "exactly one trigger"),
        ('name = "R6"\nlaw = "l-psi"\nleader = "R5"', 'name = "R9"\nlaw = "l-psi"\nleader = "R5"',
         "transitions[0].followers[1].name", "not a follower"),
        ('leader = "R1"\nl = 0.8', 'leader = "R6"\nl = 0.8',
         "transitions[0].followers[0].leader", "no order"),
        ("range = 3.0", "range = 0.4", "transitions[0]", "cannot sense"),
    ],
)  # fmt: skip
def test_bad_walls_and_transitions_exit_2(tmp_path, capsys, old, new, key, words):
    path = tmp_path / "bad.toml"
    path.write_text(_corridor(old, new))
    assert main(["run", str(path), "--out", str(tmp_path / "o"), "--no-plots"]) == 2
    err = capsys.readouterr().err.strip().splitlines()
    assert len(err) == 1 and f": {key}: " in err[0] and words in err[0], err
    assert not (tmp_path / "o").exists()


def test_sensing_range_alone_keeps_sensing_exact():
    scenario = loads_scenario(_corridor("range = 3.0", "range = 2.5"), "c.toml")
    assert scenario.sensing is None and scenario.sensing_range == 2.5

"""Formations among obstacles: switching with hysteresis, shape changes, collision checks and
the paper's four experiments."""

import math
from importlib import resources

import numpy as np
import pytest

from formation.control import (
    Disc,
    Follower,
    Formation,
    LPsiLaw,
    Mode,
    SegmentMotion,
    Simulator,
    Switching,
    Trajectory,
)
from formation.control.analysis.collision import check_collisions
from formation.control.engine.settings import LoopSettings
from formation.control.events.shape_change import ShapeChange, desired_schedule
from formation.control.laws.barrier import SafetyFilter
from formation.control.model.unicycle import castor_np
from formation.scenarios import builtin_names, load_scenario, loads_scenario, run
from formation.scenarios.report.findings import switches

L_PSI, L_OBSTACLE = Mode.L_PSI, Mode.L_OBSTACLE
PAIR = Formation("L", (Follower("F", LPsiLaw("L", 1.0, 2.2)),), d=0.25)
DISC = Disc((4.0, 0.9), 0.2)


def _pass_the_disc(switching, backend="c", steps=1600):
    simulator = Simulator(PAIR, LoopSettings((DISC,), switching), backend=backend)
    start = [[0, 0, 0], [-0.85, 0.8, 0.0]]
    return simulator.run(SegmentMotion.constant(0.5, 0.0, steps * 0.01), start, 0.01, steps)


def _measure(trajectory):
    """m of the switching rule: the smaller clearance of the castor and of its l–ψ place."""
    me = castor_np(trajectory.pose[:, 1], PAIR.d)
    lead = trajectory.pose[:, 0]
    place = lead[:, :2] + 1.0 * np.stack([np.cos(lead[:, 2] + 2.2), np.sin(lead[:, 2] + 2.2)], 1)
    gap = [np.linalg.norm(p - DISC.center, axis=1) - DISC.radius for p in (me, place)]
    return np.minimum(*gap)


def test_switching_follows_its_thresholds():
    rule = Switching(distance=0.3, hysteresis=0.2)
    trajectory = _pass_the_disc(rule)
    mode = trajectory.mode[:, 1]
    events = np.flatnonzero(mode[1:] != mode[:-1]) + 1
    assert len(events) == 2, "one switch to l-l and one back"
    enter, leave = events
    assert (mode[enter], mode[leave]) == (L_OBSTACLE, L_PSI)
    m = _measure(trajectory)
    # The mode of sample k is decided from the state at k.
    assert m[enter] < 0.3 <= m[enter - 1]
    assert m[leave] > 0.5 >= m[leave - 1]
    assert (trajectory.obstacle[enter:leave, 1] == 0).all()
    assert (trajectory.obstacle[:enter, 1] == -1).all()
    # In l–l the castor's clearance converges to the held clearance at the gain rate.
    me = castor_np(trajectory.pose[:, 1], PAIR.d)
    clearance = np.linalg.norm(me - DISC.center, axis=1) - DISC.radius
    held = rule.held_clearance
    k = np.arange(enter, leave)
    expected = (clearance[enter] - held) * np.exp(-2.0 * (trajectory.t[k] - trajectory.t[enter]))
    np.testing.assert_allclose(clearance[k] - held, expected, atol=1e-6)
    # ... while holding the leader distance it had when it switched.
    distance = np.linalg.norm(me - trajectory.pose[:, 0, :2], axis=1)
    np.testing.assert_allclose(distance[k], distance[enter], atol=1e-6)


@pytest.mark.parametrize("hysteresis", [0.05, 0.1, 0.2, 0.4])
def test_no_chattering(hysteresis):
    trajectory = _pass_the_disc(Switching(distance=0.3, hysteresis=hysteresis))
    mode = trajectory.mode[:, 1]
    assert np.count_nonzero(mode[1:] != mode[:-1]) <= 2


def test_switching_in_c_equals_the_vm():
    rule = Switching(distance=0.3, hysteresis=0.2)
    a, b = _pass_the_disc(rule, "c"), _pass_the_disc(rule, "casadi")
    np.testing.assert_array_equal(a.mode, b.mode)
    assert np.abs(a.pose - b.pose).max() <= 1e-12 * np.abs(b.pose).max()


def test_switching_rule_is_validated():
    with pytest.raises(ValueError, match="exceed distance"):
        Switching(distance=0.3, hysteresis=0.2, clearance=0.45)
    with pytest.raises(ValueError, match="positive"):
        Switching(distance=0.0)


def test_shape_change_schedule():
    formation = Formation("L", (Follower("F", LPsiLaw("L", 1.0, 2.0)),), 0.1)
    change = ShapeChange("F", start=1.0, duration=2.0, target=(1.5, 3.0))
    schedule = desired_schedule(formation, [change], 0.5, 10)
    shapes, rates = schedule[..., :2], schedule[..., 2:]
    np.testing.assert_allclose(shapes[:3, 0], [[1.0, 2.0]] * 3)
    np.testing.assert_allclose(shapes[4, 0], [1.25, 2.5])  # halfway: the smooth step is 1/2
    np.testing.assert_allclose(shapes[6:, 0], [[1.5, 3.0]] * 4)
    assert shapes[3, 0, 0] == pytest.approx(1.0 + 0.5 * (3 * 0.25**2 - 2 * 0.25**3))
    # Each step's rate takes its shape to the next step's: the ramp is followed, not lagged.
    np.testing.assert_allclose(shapes[:-1] + 0.5 * rates[:-1], shapes[1:], atol=1e-12)
    np.testing.assert_array_equal(rates[-1], 0.0)


def _line(xs, ys):
    n = len(xs)
    pose = np.zeros((n, 2, 3))
    pose[:, 0, 0], pose[:, 1, 1] = xs, ys
    return Trajectory(
        t=np.arange(n, dtype=float),
        pose=pose,
        control=np.zeros((n, 2, 2)),
        sin_gap=np.full((n, 2), np.nan),
        mode=np.zeros((n, 2), dtype=np.int64),
        obstacle=np.full((n, 2), -1),
        names=("A", "B"),
    )


def test_collision_gaps_are_exact_and_contacts_counted():
    trajectory = _line([0.0, 0.5, 0.9, 1.5], [1.0, 1.0, 1.0, 1.0])
    report = check_collisions(trajectory, radius=0.3, obstacles=(Disc((1.0, -0.2), 0.25),))
    centre_gap = np.hypot([0.0, 0.5, 0.9, 1.5], 1.0) - 0.6
    assert report.clearance.robot_robot == pytest.approx(centre_gap.min(), abs=1e-5)
    assert report.clearance.robot_obstacle == pytest.approx(math.hypot(0.1, 0.2) - 0.55, abs=1e-5)
    assert [(c.a, c.b) for c in report.contacts] == [("A", "obstacle 0")]
    assert report.contacts[0].t == 1.0  # in contact at t = 1 and 2: one event


def test_the_bound_catches_a_contact_between_samples():
    """A robot that drives through another between two samples: both samples are clear, the
    certified bound is not."""
    trajectory = _line([-1.0, 1.0], [0.1, 0.1])
    report = check_collisions(trajectory, radius=0.3)
    assert report.clearance.robot_robot > 0 and not report.contacts
    assert report.clearance.between_samples < 0


def _result(name, text=None):
    scenario = loads_scenario(text, name) if text else load_scenario(name)
    return run(scenario)


@pytest.mark.parametrize(
    "name", ["parallel_parking", "obstacle_line", "obstacle_optimal", "formation_change"]
)
def test_the_papers_experiments_run_clean(name):
    result = _result(name)
    summary = result.summary
    assert summary.collisions == 0
    assert summary.min_clearance.between_samples > 0
    assert summary.final_shape_error <= 1e-2
    if result.scenario.obstacles:
        switched = sorted({s.robot for s in summary.switches})
        assert switched == ["R2", "R4"]
        assert len(summary.switches) == 4


def test_after_the_obstacle_every_heading_settles_to_the_leaders():
    """Fig. 6 with Corollary 2: on a line the followers' headings converge to the leader's."""
    trajectory = _result("obstacle_line").trajectory
    heading = trajectory.pose[-1, :, 2]
    np.testing.assert_allclose(heading, heading[0], atol=1e-2)
    assert [s.to for s in switches(trajectory)] == ["l-obstacle", "l-psi"] * 2


def test_a_formation_change_that_collides_is_caught():
    """R4 asked to take R5's place in the rectangle: the check must report contacts."""
    text = load_scenario("formation_change").source
    toml = resources.files("formation.scenarios").joinpath(text).read_text()
    bad = toml.replace("l = 0.7\npsi = 3.1416", "l = 1.7\npsi = 3.1416")
    assert bad != toml
    # The safety filter off: on, it keeps R4 and R5 apart (tests/test_barrier_scenario.py).
    summary = _result("collides.toml", bad + "\n[safety_filter]\nenabled = false\n").summary
    assert summary.collisions > 0
    assert summary.min_clearance.robot_robot < 0
    assert any({c.a, c.b} == {"R4", "R5"} for c in summary.contacts)


def test_a_bearing_change_turns_the_shorter_way_behind_the_leader():
    """ψ from 3.0 to −3.0 passes behind the leader (through π), not round in front (through 0),
    and the follower stays behind its leader all the way."""
    from formation.control.analysis.shape import shape_values
    from formation.control.events.shape_change import ShapeChange, desired_schedule

    pair = Formation("L", (Follower("F", LPsiLaw("L", 1.0, 3.0)),), 0.1)
    dt, steps = 0.01, 1000
    schedule = desired_schedule(pair, (ShapeChange("F", 2.0, 4.0, (1.0, -3.0)),), dt, steps)
    psi = schedule[:, 0, 1]
    assert np.abs(psi).min() >= 3.0 - 1e-12  # |ψ| ≥ 3: behind, the long way is never taken
    assert psi[0] == 3.0 and abs(psi[-1] + 3.0) < 1e-12
    start = np.array([[0.0, 0.0, 0.0], [-1.1, 0.14, 0.0]])
    motion = SegmentMotion.constant(0.5, 0.0, dt * steps)
    trajectory = Simulator(pair, backend="casadi").run(motion, start, dt, steps, schedule)
    bearing = shape_values(pair, trajectory)[:, 0, 1]
    assert np.abs(bearing).min() > np.pi / 2  # the castor never comes round in front


def test_the_grid_finds_every_pair_that_comes_near():
    from formation.control.analysis.broadphase import near_pairs

    rng = np.random.default_rng(7)
    walk = np.cumsum(rng.normal(0.0, 0.05, (300, 80, 2)), axis=0) + rng.uniform(0, 20, (1, 80, 2))
    i, j = near_pairs(walk, reach=1.0)
    distance = np.linalg.norm(walk[:, :, None] - walk[:, None, :], axis=-1).min(axis=0)
    truth = {(a, b) for a, b in zip(*np.nonzero(distance < 1.0), strict=True) if a < b}
    assert truth <= set(zip(i.tolist(), j.tolist(), strict=True))
    assert len(i) < 80 * 79 / 2  # and not every pair
    # One sample (a run that diverged at once) has nothing to walk: an exit 1 before.
    i, j = near_pairs(walk[:1], reach=1.0)
    first = np.linalg.norm(walk[0, :, None] - walk[0, None, :], axis=-1)
    assert {(a, b) for a, b in zip(*np.nonzero(first < 1.0), strict=True) if a < b} <= set(
        zip(i.tolist(), j.tolist(), strict=True)
    )


def test_a_big_formation_is_checked_as_if_every_pair_were(monkeypatch):
    import formation.control.analysis.collision as collision
    from formation.scenarios.jobs.compare import at_shape, v_formation

    formation = v_formation(101)
    # The safety filter off: its neighbour search makes the VM's step grow as R².
    unfiltered = LoopSettings(barrier=SafetyFilter(enabled=False))
    trajectory = Simulator(formation, unfiltered, backend="casadi").run(
        SegmentMotion(((2.0, 0.5, 0.0), (2.0, 0.5, 0.4))), at_shape(formation), 0.02, 200
    )
    grid = check_collisions(trajectory, 0.15, (Disc((3.0, 0.5), 0.3),))
    monkeypatch.setattr(collision, "ALL_PAIRS_ROBOTS", 10_000)
    every = check_collisions(trajectory, 0.15, (Disc((3.0, 0.5), 0.3),))
    assert grid == every


REVERSE_S, SATURATED = 0.5, 0.05
"""The motion budget's reversing (s) and saturation (fraction of the run)."""


def _within_motion_budget(result) -> list[str]:
    """What breaks the motion budget of a drivable formation: no turnaround (heading within
    2 rad of the lead robot's), little reversing (≤ 0.5 s, never faster than 0.1 m/s), little
    saturation (≤ 5 % of the run)."""
    broken = []
    for robot, m in result.summary.motion.items():
        if m.max_heading_offset >= 2.0:
            broken.append(f"{robot} turns {m.max_heading_offset:.2f} rad")
        if m.reverse_s > REVERSE_S or m.min_v < -0.1:
            broken.append(f"{robot} reverses {m.reverse_s:.2f} s, at {m.min_v:.2f} m/s")
        if m.saturated_s > SATURATED * result.scenario.duration:
            broken.append(f"{robot} saturated {m.saturated_s:.2f} s")
    return broken


def _what_the_filter_spends(result, laws_alone) -> list[str]:
    """What breaks the motion budget in what the safety filter adds to the laws' own motion:
    at most 0.1 rad more heading offset (5 % of the budget's 2 rad), 0.5 s more reversing,
    5 % of the run more saturation, never faster reversing than 0.1 m/s."""
    broken = []
    for robot, m in result.summary.motion.items():
        alone = laws_alone.summary.motion[robot]
        if m.max_heading_offset > alone.max_heading_offset + 0.1:
            broken.append(f"{robot} turns {m.max_heading_offset - alone.max_heading_offset:.2f}")
        if m.reverse_s > alone.reverse_s + REVERSE_S or m.min_v < -0.1:
            broken.append(f"{robot} reverses {m.reverse_s - alone.reverse_s:.2f} s more")
        if m.saturated_s > alone.saturated_s + SATURATED * result.scenario.duration:
            broken.append(f"{robot} saturated {m.saturated_s - alone.saturated_s:.2f} s more")
    return broken


BEYOND_THE_LAWS = {"v_turns"}
"""Built-ins whose leader does what its formation's laws cannot follow within the motion
budget: v_turns' leader turns where its V cannot follow (what the issue asks of it), and the
laws alone turn its followers round and reverse them (R3 by 6.4 rad, 2.7 s; with the filter
off they also collide). No leader program of its V within the limits does both (collide
without the filter, keep the budget with it: 120 programs tried, docs/safety.md). There the
budget is the filter's: what it adds to the laws' own motion stays within the budget."""


def _grouped(names: list[str]) -> list[object]:
    """corridor_bend's runs share one plan (conftest): in one test process."""
    group = pytest.mark.xdist_group("corridor_bend")
    return [pytest.param(n, marks=group) if n == "corridor_bend" else n for n in names]


@pytest.mark.parametrize("name", _grouped(builtin_names()))
def test_every_builtin_declares_a_real_robot_and_drives_within_it(name):
    """v_max ≤ 1.5 m/s, w_max ≤ 3 rad/s, a_max ≤ 2.5 m/s², alpha_max ≤ 8 rad/s² and a control
    rate of 10–200 Hz, a real differential-drive robot's; no command beyond them, measured from
    the trajectory; the motion budget kept; no contacts and the formation reached."""
    result = _result(name)
    robot, formation = result.scenario.robot, result.scenario.formation
    assert formation.v_max is not None and formation.v_max <= 1.5
    assert formation.w_max is not None and formation.w_max <= 3.0
    assert robot.a_max is not None and robot.a_max <= 2.5
    assert robot.alpha_max is not None and robot.alpha_max <= 8.0
    assert robot.rate is not None and 10.0 <= robot.rate <= 200.0
    tick = result.scenario.ticks * result.scenario.dt
    trajectory = result.trajectory
    present = trajectory.mode != Mode.REMOVED
    change = np.abs(np.diff(trajectory.control, axis=0)) / tick
    change[~(present[1:] & present[:-1])] = 0.0
    assert change[..., 0].max() <= robot.a_max * (1 + 1e-9)
    assert change[..., 1].max() <= robot.alpha_max * (1 + 1e-9)
    for motion in result.summary.motion.values():
        assert motion.max_abs_v <= formation.v_max * (1 + 1e-9)
        assert motion.max_abs_w <= formation.w_max * (1 + 1e-9)
        assert motion.max_abs_a <= robot.a_max * (1 + 1e-9)
        assert motion.max_abs_alpha <= robot.alpha_max * (1 + 1e-9)
    if name in BEYOND_THE_LAWS:
        text = resources.files("formation.scenarios").joinpath(result.scenario.source).read_text()
        alone = _result(f"{name}_alone.toml", text + "\n[safety_filter]\nenabled = false\n")
        assert _within_motion_budget(alone) != []  # the laws alone break it
        assert _what_the_filter_spends(result, alone) == []
    else:
        assert _within_motion_budget(result) == []
    assert result.summary.collisions == 0 and result.summary.final_shape_error <= 1e-2


DROP_BACK = """
name = "drop_back"
duration = 20.0
dt = 0.01

[robot]
d = 0.2
radius = 0.15
v_max = 1.5
w_max = 3.0

[leader]
name = "L"
start = [0.0, 0.0, 0.0]
segments = [[20.0, 0.5, 0.0]]

[[followers]]
name = "F"
law = "l-psi"
leader = "L"
l = 1.0
psi = 3.141592653589793

[[changes]]
robot = "F"
at = 2.0
over = 1.0
l = 3.0
psi = 3.141592653589793
"""


def test_a_shape_change_too_fast_to_drive_is_lengthened_to_its_closed_form(monkeypatch):
    """F straight behind drops back 2 m. In 1 s it reversed at 1.5 m/s for 1 s; paced, the
    change takes 1.5 × 2 m / (0.75 × 0.5 m/s) = 8 s and F's slowest speed is the leader's
    less the ramp's peak, 0.5 − 1.5 × 2 / 8 = 0.125 m/s: it slows down, never reverses."""
    from formation.control.events import pacing

    warned: list[str] = []
    result = run(loads_scenario(DROP_BACK, "drop_back.toml"), progress=warned.append)
    assert [w for w in warned if "changes[0] (F) takes 8 s, not 1 s" in w]
    v = result.trajectory.control[:-1, 1, 0]
    assert abs(v.min() - 0.125) < 2e-3 and result.summary.motion["F"].reverse_s == 0.0
    assert result.summary.final_shape_error < 1e-9
    monkeypatch.setattr(pacing, "RELATIVE_SPEED", 1e9)
    unpaced = run(loads_scenario(DROP_BACK, "drop_back.toml")).summary.motion["F"]
    assert unpaced.reverse_s > 0.9 and unpaced.min_v == -1.5


def test_a_shape_change_is_paced_for_the_leader_as_it_will_drive():
    """With the leader stopped by a fault before the change, the change is paced for a leader
    at the floor speed (0.1 m/s: 1.5 × 2 / (0.75 × 0.1) = 40 s), not for the 0.5 m/s it would
    have driven without the fault (8 s, as it was paced before)."""
    stopped = DROP_BACK + '\n[[faults]]\nrobot = "L"\nat = 1.0\nkind = "stop"\n'
    warned: list[str] = []
    run(loads_scenario(stopped, "stopped.toml"), progress=warned.append)
    assert [w for w in warned if "changes[0] (F) takes 40 s, not 1 s" in w], warned


def test_an_ll_shape_no_triangle_can_meet_is_reported(tmp_path):
    """l = (0.2, 5) with leaders about 1 m apart ran with a 4.25 m final error and no word."""
    from commands import formation_cli, strict_json, write_scenario
    from fixtures import USER_SCENARIO

    from formation.control.analysis.shape import unreachable_shapes
    from formation.scenarios import loads_scenario

    assert unreachable_shapes(loads_scenario(USER_SCENARIO).formation) == []
    text = USER_SCENARIO.replace("l = [1.0, 1.0]", "l = [0.2, 5.0]")
    (found,) = unreachable_shapes(loads_scenario(text).formation)
    assert found.robot == "D" and (found.l1, found.l2) == (0.2, 5.0)
    assert abs(found.l1 - found.l2) > found.span > 0.5
    write_scenario(tmp_path, text)
    done = formation_cli("run", "s.toml", "--out", "o", "--no-plots", cwd=tmp_path)
    assert done.returncode == 0, done.stderr
    assert "warning: D's l-l shape (l1, l2) = (0.2, 5) m cannot be met" in done.stderr
    assert strict_json(tmp_path / "o" / "summary.json")["unreachable"][0]["robot"] == "D"

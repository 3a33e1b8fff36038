"""The leader tracking its plan at its control rate: what the engine executes stays outside the
margin the plan certified where the plan's commands driven open loop did not, and the
certificate of the held commands' arcs is never above the engine's least gap and close to it."""

import math
from dataclasses import dataclass

import numpy as np
import pytest
from scipy.integrate import solve_ivp

from formation.control import Follower, Formation, LoopSettings, LPsiLaw
from formation.control.laws.tracking import Box, TrackedMotion, Tracking, arc_command
from formation.control.model.leader import DrivenMotion, Driver, drive
from formation.control.model.obstacles import Disc
from formation.control.rollout import Body, rollout
from formation.planner import Mesh, Planner, PlanningProblem
from formation.planner.executed import certified_clearance, held_motion

DT, RATE, A_MAX, ALPHA_MAX = 0.01, 50.0, 2.0, 8.0
DISC = Disc((4.0, 0.1), 1.0)
# The planner benchmarks' disc problem (benchmarks/planner_speed.py), its plan grazing the disc.
PROBLEM = PlanningProblem(
    (0.0, 0.0, 0.0),
    (8.0, 0.0, 0.0),
    10.0,
    obstacles=(DISC,),
    robot_radius=0.3,
    v_min=-1.5,
    v_max=1.5,
    w_max=2.0,
    mesh=Mesh(intervals=50),
)
STEPS = 1000
FROM_REST = Tracking(
    (0.0, 0.0, 0.0), RATE, A_MAX, ALPHA_MAX, Box(-1.5, 1.5, 2.0), initial=(0.0, 0.0)
)


@dataclass(frozen=True, eq=False)
class Replayed:
    """Stage velocities given in full (a ``LeaderMotion``)."""

    stages: np.ndarray

    def stage_controls(self, dt: float, steps: int) -> np.ndarray:
        return self.stages[:steps]


@pytest.fixture(scope="module")
def plan():
    return Planner(PROBLEM).solve()


def _engine_leader(motion) -> np.ndarray:
    """The lead robot's poses as the C engine rolls it out (a follower far behind)."""
    formation = Formation("R1", (Follower("R2", LPsiLaw("R1", 1.5, math.pi)),), 0.2)
    start = [[0.0, 0.0, 0.0], [-1.5, 0.0, 0.0]]
    body = Body(0.3, A_MAX, ALPHA_MAX)
    run = rollout(formation, motion, start, DT, STEPS, settings=LoopSettings(rate=RATE), body=body)
    return run.trajectory.pose[:, 0]


def _gap(pose: np.ndarray) -> float:
    """The least sampled gap between the leader and the grown disc."""
    return float((np.linalg.norm(pose[:, :2] - DISC.center, axis=1)).min()) - (
        PROBLEM.grown_radius(DISC)
    )


def test_from_rest_feedback_keeps_the_certified_margin_open_loop_did_not(plan):
    assert plan.clearance is not None and plan.clearance >= 0
    driver = Driver(DT, rate=RATE, a_max=A_MAX, alpha_max=ALPHA_MAX)
    driver.command = np.zeros(2)  # at rest before the start
    open_loop = _engine_leader(Replayed(driver.drive(plan.stage_controls(DT, STEPS))))
    assert _gap(open_loop) < -0.02  # open loop it enters the margin (by 3.1 cm)
    tracked = TrackedMotion(plan, FROM_REST)
    record = tracked.run(DT, STEPS)
    executed = _engine_leader(tracked)
    np.testing.assert_allclose(executed, record.pose, rtol=0, atol=1e-9)  # nothing filtered
    held = record.motion
    certified = certified_clearance(held_motion(FROM_REST.start, held.commands, held.tick), PROBLEM)
    assert certified is not None
    assert 0 <= certified <= _gap(executed) <= certified + 1e-3
    assert record.position_error > 0.1  # it starts behind the plan and catches up


def test_the_held_commands_keep_the_limits_and_the_engine_replays_them(plan):
    held = TrackedMotion(plan, FROM_REST).run(DT, STEPS).motion
    u = np.concatenate([[FROM_REST.initial], held.commands])
    assert np.abs(np.diff(u[:, 0])).max() <= A_MAX * held.tick + 1e-12
    assert np.abs(np.diff(u[:, 1])).max() <= ALPHA_MAX * held.tick + 1e-12
    assert np.abs(u[:, 1]).max() <= PROBLEM.w_max
    stages = held.stage_controls(DT, STEPS)
    driven = DrivenMotion(held, RATE, A_MAX, ALPHA_MAX)  # as the rollout drives it
    np.testing.assert_array_equal(driven.stage_controls(DT, STEPS), stages)
    np.testing.assert_array_equal(stages[:: held.ticks, 0], held.commands)


def test_held_commands_drive_arcs_exactly():
    rng = np.random.default_rng(3)
    commands = np.column_stack([rng.uniform(-0.5, 1.5, 40), rng.uniform(-3, 3, 40)])
    tick, start = 0.02, (0.3, -0.2, 1.0)
    motion = held_motion(start, commands, tick)
    x = np.array(start)
    for k, (v, w) in enumerate(commands):
        sol = solve_ivp(
            lambda t, s, v=v, w=w: [v * np.cos(s[2]), v * np.sin(s[2]), w],
            (0, tick),
            x,
            "DOP853",
            rtol=1e-13,
            atol=1e-13,
        )
        x = sol.y[:, -1]
        end = np.searchsorted(motion.t, (k + 1) * tick - 1e-12)
        np.testing.assert_allclose(motion.pose[end], x, rtol=0, atol=1e-10)
    # The arc command that takes one pose to another, held, lands on it.
    target = motion.pose[np.searchsorted(motion.t, tick - 1e-12)]
    back = held_motion(start, np.array([arc_command(start, target, tick)]), tick)
    np.testing.assert_allclose(back.pose[-1], target, rtol=0, atol=1e-12)


def test_corridor_bend_executes_within_its_certified_margin():
    from fixtures import builtin_text

    from formation.scenarios import loads_scenario, run

    scenario = loads_scenario(builtin_text()["corridor_bend"])
    result = run(scenario)
    problem, plan = scenario.planning, result.plan
    summary = result.summary.plan
    assert problem is not None and plan is not None and summary is not None

    def gap(pose: np.ndarray) -> float:
        return min(
            float((w.distance(pose[:, :2]) - problem.wall_clearance).min()) for w in problem.walls
        )

    executed = gap(result.trajectory.pose[:, 0])
    certified = summary.executed_clearance
    assert certified is not None and plan.clearance is not None
    assert 0 <= certified <= executed <= certified + 1e-3
    robot = scenario.robot
    stages = DrivenMotion(plan, robot.rate, robot.a_max, robot.alpha_max).stage_controls(
        scenario.dt, scenario.steps
    )
    open_loop = drive(stages, scenario.start[0], scenario.dt)
    assert gap(open_loop) < -0.005  # open loop it came 7.4 mm inside
    assert summary.tracking_error_m is not None and summary.tracking_error_m < 1e-3
    assert summary.tracking_error_rad is not None and summary.tracking_error_rad < 1e-3
    record = result.summary.to_dict()["plan"]
    assert record["tracking_error_m"] == summary.tracking_error_m


def test_a_replanning_leader_observes_the_motion_it_executes():
    from fixtures import builtin_text

    from formation.scenarios import loads_scenario
    from formation.scenarios.jobs.pipeline import plan_leader

    scenario = loads_scenario(builtin_text()["crossing_turn"])
    outcome = plan_leader(scenario)
    assert outcome.receding is not None and outcome.tracked is not None
    pose = outcome.tracked.pose
    for plan, start in zip(outcome.receding.plans[1:], outcome.receding.starts[1:], strict=True):
        planned_from = plan.pose_at([0.0])[0]
        np.testing.assert_allclose(planned_from, pose[round(start / scenario.dt)], atol=1e-9)


def test_a_shared_plan_is_tracked_at_each_variants_rate():
    """A sweep plans once per planning problem; a variant at another rate tracks it at its own."""
    from dataclasses import replace

    from fixtures import builtin_text

    from formation.scenarios import loads_scenario, run
    from formation.scenarios.jobs.pipeline import plan_leader

    scenario = loads_scenario(builtin_text()["obstacle_optimal"])
    shared = plan_leader(scenario)
    slower = replace(scenario, robot=replace(scenario.robot, rate=25.0))
    reused = run(slower, leader_plan=shared).summary.plan
    fresh = run(slower).summary.plan
    assert reused is not None and fresh is not None and shared.tracked is not None
    assert reused.tracking_error_m == fresh.tracking_error_m
    assert reused.executed_clearance == fresh.executed_clearance
    assert reused.tracking_error_m != shared.tracked.position_error


def _detour(**robot: float):
    """The built-in ``planned_detour`` with its robot's settings replaced, as parsed."""
    import re

    from fixtures import builtin_text

    from formation.scenarios import loads_scenario

    text = builtin_text()["planned_detour"]
    for key, value in robot.items():
        text, count = re.subn(rf"(?m)^{key} = .*$", f"{key} = {value!r}", text)
        assert count == 1, key
    return loads_scenario(text)


@pytest.mark.parametrize("rate", [5.0, 2.0])
def test_at_low_rates_the_tracked_leader_settles(rate):
    """With gains fixed for 50 Hz, k_x T = 2 at 5 Hz: the turn rate switched between ±w_max
    all run (0.40 m from the plan at 5 Hz, 0.63 m at 2 Hz); capped to the sampled loop's
    stable range, it follows the plan."""
    from formation.scenarios.jobs.pipeline import leader_motion

    _, outcome = leader_motion(_detour(rate=rate))
    assert outcome is not None
    record = outcome.tracked
    assert record is not None and record.motion.tick == pytest.approx(1 / rate)
    assert record.position_error < 0.02 and record.heading_error < 0.02
    w = record.motion.commands[:, 1]
    assert np.abs(w).max() < 0.5 * 2.0  # never at its limits: no limit cycle


def test_the_gains_are_as_given_where_the_tick_is_short():
    from formation.control.laws.tracking import Gains, kanayama

    pose, reference = np.array([0.0, 0.0, 0.1]), np.array([0.05, 0.02, 0.0])
    feedforward = np.array([1.5, 0.3])
    at_50hz = kanayama(pose, reference, feedforward, Gains(), 0.02)
    np.testing.assert_array_equal(at_50hz, kanayama(pose, reference, feedforward, Gains()))
    slow = kanayama(pose, reference, feedforward, Gains(), 0.2)
    assert np.abs(np.subtract(slow, at_50hz)).max() > 0.1


def test_a_leader_that_cannot_follow_its_plan_warns():
    """The first command is free (under way): with a vanishing a_max the leader holds it all
    run, metres from its plan, and said nothing."""
    from formation.control.laws.tracking import TOLERANCE_M
    from formation.scenarios import run

    said: list[str] = []
    result = run(_detour(a_max=1e-300), progress=said.append)
    plan = result.summary.plan
    assert plan is not None and plan.tracking_error_m is not None
    assert plan.tracking_error_m > TOLERANCE_M
    assert any(m.startswith("warning: the leader tracks its plan only to within") for m in said)


def test_the_certificate_does_not_hold_where_the_safety_filter_moved_the_leader():
    """At a_max 0.4, alpha_max 1.0 the filter moves the leader 10 cm into the margin the
    tracked motion's certificate says it keeps; the summary said certified."""
    from formation.planner.executed import DEVIATION_M
    from formation.scenarios import run

    said: list[str] = []
    moved = run(_detour(a_max=0.4, alpha_max=1.0), progress=said.append).summary.plan
    assert moved is not None and moved.leader_deviation_m is not None
    assert moved.executed_clearance_holds is False and moved.leader_deviation_m > 0.01
    assert any("executed_clearance does not hold" in m for m in said)
    kept = run(_detour()).summary.plan
    assert kept is not None and kept.executed_clearance_holds is True
    assert kept.leader_deviation_m is not None and kept.leader_deviation_m <= DEVIATION_M


def test_a_reused_plan_is_certified_among_the_runs_own_discs():
    """A plan handed to run() kept the first scenario's certificate among other discs."""
    from dataclasses import replace

    from formation.scenarios import run
    from formation.scenarios.jobs.pipeline import leader_motion

    scenario = _detour()
    _, shared = leader_motion(scenario)
    assert shared is not None
    disc = scenario.obstacles[0]
    closer = replace(scenario, obstacles=(replace(disc, radius=disc.radius + 0.1),))
    reused = run(closer, leader_plan=shared).summary.plan
    fresh = run(closer).summary.plan
    assert reused is not None and fresh is not None and shared.executed_clearance is not None
    assert reused.executed_clearance == fresh.executed_clearance
    assert reused.executed_clearance == pytest.approx(shared.executed_clearance - 0.1, abs=1e-3)


def test_the_trackers_arc_on_floats_is_the_closed_form_of_arcs():
    """The tracker integrates one arc at a time on floats (math, not NumPy, per tick): the
    same operations as the vectorised :func:`arcs` the certificate uses, so the same poses up
    to the last bit's rounding of sin and cos, straight lines (ω = 0) included."""
    from formation.control.model.leader import arc, arcs, sinc

    rng = np.random.default_rng(7)
    starts = rng.uniform(-5, 5, (200, 3))
    commands = np.column_stack([rng.uniform(-1.5, 1.5, 200), rng.uniform(-3, 3, 200)])
    commands[:20, 1] = 0.0
    s = np.array([0.01, 0.02, 0.1, 1.0])
    ours = np.array(
        [[arc(x.tolist(), v, w, t) for t in s] for x, (v, w) in zip(starts, commands, strict=True)]
    )
    np.testing.assert_allclose(ours, arcs(starts, commands, s), rtol=0, atol=1e-14)
    x = rng.uniform(-10, 10, 200)
    np.testing.assert_allclose([sinc(a) for a in x], np.sinc(x / np.pi), rtol=1e-15, atol=0)
    assert sinc(0.0) == 1.0


def test_the_limits_on_floats_clip_as_numpy_does():
    """The per-tick box and rate limits, on floats, give ``np.minimum(high, np.maximum(low,
    x))``: inside, at and beyond the bounds, infinite bounds, NaN anywhere."""
    from formation.control.model.leader import clipped

    nan, inf = math.nan, math.inf
    cases = [(0.3, -1, 1), (-2, -1, 1), (2, -1, 1), (1, -1, 1), (5, -inf, inf), (0.5, 1, -1)]
    cases += [(nan, -1, 1), (0.0, nan, 1), (0.0, -1, nan)]
    for x, low, high in cases:
        expected = float(np.minimum(high, np.maximum(low, x)))
        got = clipped(x, low, high)
        assert got == expected or (math.isnan(got) and math.isnan(expected)), (x, low, high)


@dataclass(frozen=True)
class _Weave:
    """A reference weaving along x, its poses computed time by time on floats (each the same
    however many times are asked with it)."""

    def pose_at(self, t: np.ndarray) -> np.ndarray:
        rows = [[0.8 * s, 0.3 * math.sin(2 * s), math.atan2(0.6 * math.cos(2 * s), 0.8)] for s in t]
        return np.array(rows, dtype=float).reshape(-1, 3)


def _step_by_step(follow: Tracking, reference: _Weave, pieces: list[int], dt: float):
    """The tracker as its definition reads, one step at a time: at each tick Kanayama's command
    about the arc from the reference there to a tick later, in the box, within the rate limits
    of the last command; each pose the arc held from the last tick or the piece's start; the
    errors the largest from the reference at each step."""
    from formation.control.laws.tracking import kanayama, wrap
    from formation.control.model.leader import arc, clipped

    limits = follow.tracker(dt)  # its tick and rate bounds
    T, box, (dv, dw) = limits.ticks * dt, follow.box, limits.bound
    pose, command = follow.start, follow.initial
    commands, poses, distance, heading, step = [], [], 0.0, 0.0, 0
    for count in pieces:
        anchor, held = pose, 0
        for _ in range(count):
            if step % limits.ticks == 0:
                now, then = reference.pose_at(np.array([step * dt, step * dt + T])).tolist()
                v, w = kanayama(pose, now, arc_command(now, then, T), follow.gains, T)
                v, w = clipped(v, box.v_min, box.v_max), clipped(w, -box.w_max, box.w_max)
                if command is not None:
                    v = clipped(v, command[0] - dv, command[0] + dv)
                    w = clipped(w, command[1] - dw, command[1] + dw)
                command, anchor, held = (v, w), pose, 0
                commands.append(command)
            assert command is not None
            held, step = held + 1, step + 1
            pose = arc(anchor, *command, held * dt)
            poses.append(pose)
            ex, ey, eth = (np.array(pose) - reference.pose_at(np.array([step * dt]))[0]).tolist()
            distance = max(distance, math.sqrt(ex * ex + ey * ey))
            heading = max(heading, abs(float(wrap(np.array(eth)))))
    return np.array(commands).reshape(-1, 2), np.array([follow.start, *poses]), distance, heading


@pytest.mark.parametrize("rate", [None, 50.0, 20.0])
def test_the_tracker_driven_in_pieces_is_its_step_by_step_definition_bit_for_bit(rate):
    """Pieces begun and ended between ticks, shorter than a tick, empty: the commands, poses
    and errors are those of the step-by-step loop, to the bit, with limits and without."""
    pieces = [0, 3, 1, 7, 0, 12, 5, 2, 9]
    start = (0.05, -0.1, 0.2)
    for follow in (
        Tracking(start, rate, A_MAX, ALPHA_MAX, Box(-0.5, 1.0, 1.5), initial=(0.0, 0.0)),
        Tracking(start, rate),
    ):
        tracker, commands, poses = follow.tracker(DT), [], [np.array([start])]
        for count in pieces:
            decided, driven = tracker.drive(_Weave(), count)
            commands.append(decided)
            poses.append(driven)
        ours = (np.concatenate(commands), np.concatenate(poses))
        want, path, distance, heading = _step_by_step(follow, _Weave(), pieces, DT)
        assert np.array_equal(ours[0], want) and np.array_equal(ours[1], path)
        assert (tracker.position_error, tracker.heading_error) == (distance, heading)
        assert distance > 1e-3  # the tracker corrects a real error

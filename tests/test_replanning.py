"""Moving discs and the receding-horizon leader: the planner's exact clearance of a moving
disc, re-solves that fail keep the plan in force, and the crossing scenario, clean with
replanning and in contact without."""

import math
import re
from dataclasses import replace

import numpy as np
import pytest
from fixtures import builtin_text

from formation.control.model.obstacles import Disc
from formation.planner import Mesh, Planner, PlanningProblem
from formation.planner.braking import Braking
from formation.planner.footprint import Footprint, FootprintPlanner, footprint_clearance
from formation.planner.receding import Observation, Replanning, plan_receding
from formation.planner.solve import PlanError
from formation.scenarios import loads_scenario, run
from formation.scenarios.plots.predicted import predictions
from formation.scenarios.report.output import obstacle_centers
from formation.scenarios.report.summary import PlanSummary
from formation.scenarios.spec.errors import ScenarioError
from formation.scenarios.spec.load import read_scenario_text

CROSSING = Disc((5.0, -5.0), 0.5, (0.0, 0.5))


def _problem(**changes):
    base = dict(
        start=(0.0, 0.0, 0.0),
        goal=(10.0, 0.0, 0.0),
        duration=20.0,
        obstacles=(CROSSING,),
        robot_radius=0.15,
        v_max=1.0,
        w_max=2.0,
        mesh=Mesh(intervals=30),
    )
    return PlanningProblem(**(base | changes))


def test_the_planned_clearance_of_a_moving_disc_is_exact():
    """The relative position of path and moving disc is still a polynomial per interval: the
    plan's clearance is its true minimum (100,000 samples come no lower)."""
    problem = _problem()
    result = Planner(problem).solve()
    t = np.linspace(0.0, result.duration, 100_001)
    gap = np.linalg.norm(result.pose_at(t)[:, :2] - CROSSING.center_at(t), axis=-1)
    sampled = float(gap.min()) - problem.grown_radius(CROSSING)
    assert result.clearance is not None and result.clearance >= -1e-7
    assert result.clearance <= sampled + 1e-9 and sampled - result.clearance < 1e-6
    # Seen still (where it starts), the same disc leaves the straight path free: it is hit.
    still = Planner(_problem(obstacles=(Disc(CROSSING.center, CROSSING.radius),))).solve()
    moving_gap = np.linalg.norm(still.pose_at(t)[:, :2] - CROSSING.center_at(t), axis=-1)
    assert moving_gap.min() < problem.grown_radius(CROSSING)


def test_a_failed_replan_brakes_along_the_last_plan_within_a_max(monkeypatch):
    """A failed re-solve used to leave the last plan in force, the leader driving on at speed
    along a plan made among an older prediction. Now it brakes along that plan's path at
    a_max, says so (``braked``), and the next re-solve that finds a plan takes over."""
    problem = _problem()
    planner = Planner(problem)
    solve = planner.solve
    failing = {"now": False}

    def flaky(*args, **kwargs):
        if failing["now"]:
            raise PlanError("maximum iterations exceeded", "a test")
        return solve(*args, **kwargs)

    def observe(t, so_far):
        failing["now"] = 3.0 < t < 7.0
        pose = so_far.pose_at([t])[0]
        return Observation(tuple(float(v) for v in pose), tuple(o.at(t) for o in problem.obstacles))

    monkeypatch.setattr(planner, "solve", flaky)
    receding = plan_receding(
        planner, problem, Replanning(2.0), problem.duration, observe=observe, a_max=0.5
    )
    assert receding.replans == 9 and receding.failures == 2
    assert [(b.t, b.status) for b in receding.braked] == [
        (4.0, "maximum iterations exceeded"),
        (6.0, "maximum iterations exceeded"),
    ]
    assert receding.starts[:4] == (0.0, 2.0, 4.0, 8.0)
    brake, plan = receding.plans[2], receding.plans[1]
    assert isinstance(brake, Braking)
    v0 = float(plan.velocity_at([2.0])[0, 0])
    assert v0 > 0.3
    times = np.linspace(4.0, 7.99, 400)  # a plan again from 8 s
    v = receding.velocity_at(times)[:, 0]
    np.testing.assert_allclose(v, np.maximum(v0 - 0.5 * (times - 4.0), 0.0), atol=1e-9)
    assert brake.duration == pytest.approx(v0 / 0.5)
    path = plan.pose_at(np.linspace(0.0, plan.duration, 20001))[:, :2]
    for xy in receding.pose_at(times)[:, :2]:  # on the last plan's path
        assert np.linalg.norm(path - xy, axis=1).min() < 1e-3
    summary = PlanSummary.of(receding.first, 0.0, receding)
    assert summary.replan_braked == [4.0, 6.0] and summary.replan_failures == 2


def test_a_crossing_disc_is_avoided_planned_once_with_its_prediction_and_replanning():
    """``crossing``'s "planned once" case froze the disc where it started; the leader now
    plans among the constant velocity it measures at the start, which for this disc is its
    future: planned once or replanning, nobody touches it."""
    text = builtin_text()["crossing"]
    result = run(loads_scenario(text))
    summary = result.summary
    assert summary.collisions == 0 and summary.final_shape_error < 1e-2
    assert summary.plan is not None and summary.plan.replans == 79
    assert summary.plan.replan_failures == 0 and summary.plan.replan_time_s is not None
    assert summary.plan.prediction_error_max is not None
    assert summary.plan.prediction_error_max < 1e-9  # its future is a constant velocity
    centres = obstacle_centers(result.scenario.obstacles, result.trajectory.t)
    assert centres.shape == (len(result.trajectory.t), 1, 2)
    np.testing.assert_allclose(centres[-1, 0], [10.0, -12.0 + 0.6 * 40.0])
    planned_once = loads_scenario(text.replace("replan = 0.5", "replan = 0"))
    assert planned_once.replanning is None
    (seen,) = planned_once.planning.obstacles
    np.testing.assert_allclose(seen.velocity, (0.0, 0.6), atol=1e-12)
    once = run(planned_once).summary
    assert once.collisions == 0 and once.plan is not None and once.plan.replans is None


def _gaps(out):
    """Every robot's least gap (m) to the disc, recomputed from ``trajectory.npz``."""
    data = np.load(out / "trajectory.npz")
    centre = data["obstacle_center"][:, 0, :]  # (T, 2)
    gap = np.linalg.norm(data["pose"][:, :, :2] - centre[:, None, :], axis=-1)
    return gap.min(axis=0) - 0.5 - 0.15, data


def test_a_disc_that_turns_after_the_first_plan_needs_replanning(tmp_path, monkeypatch):
    """``crossing_turn``: the disc's prediction at the start never meets the path; at 4 s it
    turns across it. Planned once, the leader drives into it; replanning from where it
    measures itself, among the discs as it then predicts them, nobody touches it. Every
    re-solve used to start from the plan's own pose; it now starts from the leader's pose as
    the rollout drives it (50 Hz, acceleration limits): the trajectory's."""
    from formation.planner import receding
    from formation.scenarios.report.output import write_run

    starts: list[tuple[float, tuple[float, ...]]] = []
    original = receding.plan_receding

    def recorded(planner, problem, replanning, end, *, observe=None, a_max=None):
        def spy(t, so_far):
            seen = observe(t, so_far)
            starts.append((t, seen.pose))
            return seen

        return original(planner, problem, replanning, end, observe=spy, a_max=a_max)

    monkeypatch.setattr(receding, "plan_receding", recorded)  # pipeline imports it per plan
    text = builtin_text()["crossing_turn"]
    scenario = loads_scenario(text)
    replanned = run(scenario)
    assert len(starts) == 79
    lead = replanned.trajectory.pose[:, 0]
    for t, pose in starts:
        np.testing.assert_allclose(pose, lead[round(t / scenario.dt)], rtol=0, atol=1e-9)
    write_run(replanned, tmp_path / "replanned")
    gaps, data = _gaps(tmp_path / "replanned")
    assert gaps.min() > 0 and replanned.summary.collisions == 0
    np.testing.assert_allclose(  # the file's centres are the path's
        data["obstacle_center"][1600, 0], (8.0, 0.0), atol=1e-12
    )
    plan = replanned.summary.plan
    assert plan is not None and plan.replan_failures == 0
    assert plan.prediction_error_max is not None and plan.prediction_error_max > 0.05
    _animation_draws_the_prediction_in_force(replanned)
    # Planned once and with the robots' safety filters off: what the plan alone leads to.
    once_text = text.replace("replan = 0.5", "replan = 0") + "\n[safety_filter]\nenabled = false\n"
    once = run(loads_scenario(once_text))
    drawn = predictions(once)  # planned once: the start's prediction, all run long
    assert drawn is not None and len(drawn.discs) == 1
    write_run(once, tmp_path / "once")
    gaps, _ = _gaps(tmp_path / "once")
    assert gaps.min() < 0 and "R1" in {c.a for c in once.summary.contacts}


def _animation_draws_the_prediction_in_force(result):
    """The animation's predicted track of the moving disc, at each re-solve, is the prediction
    that re-solve planned among, from where it put the disc then."""
    drawn, receding = predictions(result), result.receding
    assert drawn is not None and receding is not None
    assert len(receding.predictions) == len(receding.plans)
    index = next(i for i, o in enumerate(result.scenario.obstacles) if o.moving)
    truth = result.scenario.obstacles[index]
    for start, discs in zip(receding.starts[1:], receding.predictions[1:], strict=True):
        track = drawn.track(index, start + 0.25, truth)
        assert track is not None
        np.testing.assert_allclose(track[-1], discs[index].center_at(0.25), atol=1e-12)
        np.testing.assert_allclose(track[0], track[-1], atol=1e-12)


def test_replanning_is_validated():
    text = builtin_text()["crossing"]
    fine = re.sub(r"^dt = [^\n#]*", "dt = 1e-4", text, flags=re.M)  # 400,000 steps
    for source, bad, message in (
        (text, "replan = -1.0", "must be positive, or 0"),
        (text, "replan = 0\nhorizon = 5.0", "only with replan"),
        (fine, "replan = 1e-4", "at most 10,000"),  # 400,000 re-solves: refused before any
        (text, "replan = 1e-6", "at least a step"),
        (text, 'replan = 0.5\ncost = "effort"', "velocity"),
    ):
        with pytest.raises(ScenarioError, match=message):
            loads_scenario(source.replace("replan = 0.5", bad))
    assert math.isfinite(loads_scenario(text).replanning.every)


def test_an_interrupt_during_a_replan_stops_it_rather_than_counting_a_failure(monkeypatch):
    import signal

    from formation.interrupts import Interrupts

    problem = _problem()
    planner = Planner(problem)
    solve = planner.solve
    handler = Interrupts()
    monkeypatch.setattr(signal, "getsignal", lambda _: handler)

    def interrupted(*args, **kwargs):
        if kwargs.get("warm") is not None:
            handler.seen = True  # Ctrl-C, swallowed by Ipopt, which then reports a failure
            raise PlanError("user requested stop", "a test")
        return solve(*args, **kwargs)

    monkeypatch.setattr(planner, "solve", interrupted)
    with pytest.raises(KeyboardInterrupt):
        plan_receding(planner, problem, Replanning(2.0), problem.duration)


def test_a_replan_shorter_than_a_step_is_refused():
    """replan = 0.001 s at dt = 0.01 s was accepted (a re-solve a step, 10 times over)."""
    text, source = read_scenario_text("crossing")
    edited = re.sub(r"^replan = [^\n#]*", "replan = 0.001", text, flags=re.M)
    with pytest.raises(ScenarioError, match=r"planner\.replan: must be at least a step"):
        loads_scenario(edited, source)


def test_a_long_solve_reports_its_iterations_and_constraint_violation(monkeypatch):
    """corridor_bend's plan took 38.9 s with nothing printed while it ran."""
    from formation.planner import progress

    monkeypatch.setattr(progress, "QUIET_S", 0.0)
    lines: list[str] = []
    problem = _problem()
    result = Planner(problem, progress=lines.append).solve()
    # On a cold cache the planner first says it compiled its functions (tests/test_compiled.py).
    lines = [line for line in lines if not line.startswith("compiled the planner's")]
    found = [
        re.fullmatch(r"planning: iteration (\d+), constraint violation (\S+), \d+ s", line)
        for line in lines
    ]
    assert lines and all(found)
    iterations = [int(m.group(1)) for m in found if m]
    assert iterations == list(range(1, len(lines) + 1))
    assert 10 < len(lines) <= result.iterations + 1
    assert float(found[-1].group(2)) < 1e-6  # feasible at the end
    assert float(found[0].group(2)) > float(found[-1].group(2))
    quiet: list[str] = []
    monkeypatch.setattr(progress, "QUIET_S", 1.0)
    Planner(problem, progress=quiet.append).solve()  # well under a second: nothing to say
    assert [line for line in quiet if not line.startswith("compiled the planner's")] == []


def test_verbose_sends_the_solvers_log_to_stderr_and_json_stays_json(tmp_path):
    import json
    import subprocess
    import sys

    done = subprocess.run(
        [
            sys.executable,
            "-m",
            "formation",
            "plan",
            "parallel_parking",
            "--verbose",
            "--json",
            "--out",
            str(tmp_path / "plan"),
        ],
        capture_output=True,
        text=True,
        timeout=300,
    )
    assert done.returncode == 0, done.stderr
    assert json.loads(done.stdout)["scenario"] == "parallel_parking"
    assert "This program contains Fatrop" in done.stderr  # the solver's banner and its log
    assert re.search(r"^iter +objective +inf_pr", done.stderr, re.M)
    assert "plan: solve succeeded in" in done.stderr


def test_a_disc_inside_the_margin_brakes_the_leader_and_never_narrows_the_margin(monkeypatch):
    """The margin used to be narrowed, at each re-solve, to the room the leader had left: in
    crossing_walk's seed 40 the leader's gap fell from 1.52 to 0.73 m over 80 narrowed
    re-solves. Now every re-solve plans with the margin asked for; one that cannot (a disc
    1.2 m beside the leader, inside the 1.5 m margin) fails, is recorded, and the leader
    brakes within a_max."""
    problem = _problem(obstacles=(Disc((5.0, -6.0), 0.5),), margin=1.5)
    planner = Planner(problem)
    asked = []
    solve = planner.solve

    def spy(sub=None, **kwargs):
        asked.append(sub)
        return solve(sub, **kwargs)

    monkeypatch.setattr(planner, "solve", spy)

    def observe(t, so_far):  # from 2 s on, a disc 1.2 m to the leader's left, unforeseen
        x, y, heading = (float(v) for v in so_far.pose_at([t])[0])
        if t < 2.0:
            return Observation((x, y, heading), (Disc((5.0, -6.0), 0.5),))
        left = (x - 1.2 * math.sin(heading), y + 1.2 * math.cos(heading))
        return Observation((x, y, heading), (Disc(left, 0.5),), prediction_error=1.0)

    result = plan_receding(planner, problem, Replanning(2.0), 20.0, observe=observe, a_max=2.0)
    assert all(sub.margin == 1.5 and sub.obstacles[0].radius == 0.5 for sub in asked)
    assert result.failures == len(result.braked) == result.replans == 9
    assert "lies inside obstacle 0" in result.braked[0].status
    assert isinstance(result.plans[1], Braking) and len(result.plans) == 2
    v = result.velocity_at(np.linspace(2.0, 20.0, 1801))[:, 0]
    assert np.all(np.diff(v) >= -2.0 * 0.01 - 1e-9) and v[-1] == 0.0


def test_followers_places_are_kept_clear_of_the_discs():
    """The leader's plan kept only the leader (one grown disc) clear: a disc beside its way,
    clear of the leader, cut where the followers drive. With the footprint the followers'
    places keep clear too."""
    disc = Disc((5.0, 1.0), 0.3)
    problem = _problem(obstacles=(disc,), margin=0.1)
    places = Footprint(((-1.0, 0.8), (-1.0, -0.8)))
    t = np.linspace(0.0, problem.duration, 4001)
    plain = Planner(problem).solve()
    assert plain.clearance is not None and plain.clearance >= -1e-7
    assert footprint_clearance(plain.pose_at(t), t, places, problem) < -0.2
    footprinted = FootprintPlanner(problem, footprint=places)
    # Its own NLP (the places' rows), shared by the planners of the same footprint only.
    assert len(footprinted.transcription.lbg) > len(Planner(problem).transcription.lbg)
    assert FootprintPlanner(problem, footprint=places).transcription is footprinted.transcription
    kept = footprinted.solve()
    assert kept.clearance is not None and kept.clearance >= -1e-7
    # Checked at two positions a stage (footprint.py): between them a place dips by mm.
    assert footprint_clearance(kept.pose_at(t), t, places, problem) > -5e-3


def test_a_disc_predicted_at_the_goal_lengthens_the_horizon_not_narrows_the_margin():
    """crossing_walk's seed 40 at 5 Hz, without narrowing: 77 re-solves failed on "the goal
    lies inside obstacle 0", a constant-velocity prediction crossing the goal just when the
    horizon ended, and the leader stopped 9 m short. Now the horizon ends after the disc is
    predicted to have left the goal; a held-up leader is given time to reach it."""
    from formation.planner.receding import ARRIVAL_SLACK_S, REACH, arriving_clear

    crossing = Disc((10.0, -20.0), 0.5, (0.0, 1.0))  # over the goal (10, 0) from 19.35 to 20.65 s
    problem = _problem(obstacles=(crossing,), margin=0.2)
    later = arriving_clear(problem)
    grown = problem.grown_radius(crossing)
    assert later.duration == pytest.approx(20.0 + grown + ARRIVAL_SLACK_S)
    assert later.margin == problem.margin and later.obstacles == problem.obstacles
    assert math.dist(later.goal[:2], crossing.center_at(later.duration)) > grown
    clear = _problem(obstacles=(Disc((5.0, -6.0), 0.5),))
    assert arriving_clear(clear) is clear
    held = arriving_clear(replace(clear, duration=5.0))  # 10 m at 1 m/s do not fit in 5 s
    assert held.duration == pytest.approx(REACH * 10.0)

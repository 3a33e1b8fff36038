"""A replanning leader reads its pose from the plans in force where it drives, not from every
plan made so far, and drives bit for bit as it would from them all."""

import bisect
from types import SimpleNamespace

import numpy as np

from formation.control.laws.tracking import Box, Tracker, Tracking, track
from formation.planner.braking import Braking
from formation.planner.receding import RecedingPlan
from formation.scenarios.jobs.observer import DrivenLeader, in_force_from, known_pieces, tracking
from formation.scenarios.jobs.pipeline import _known_by_then
from formation.scenarios.spec.load import parse_toml, read_scenario_text
from formation.scenarios.spec.schema import parse_scenario

PLANS = 60
EVERY_S = 0.1


def _receding() -> RecedingPlan:
    """``PLANS`` motions, a new one every ``EVERY_S`` s, each its own straight drive."""
    t = np.linspace(0.0, 2.0, 41)
    plans = []
    for i in range(PLANS):
        v, w = 0.5 + 0.01 * i, 0.2 * np.sin(i)
        heading = w * t + 0.05 * i
        pose = np.stack([0.05 * i + v * t, 0.01 * i + 0.1 * t**2, heading], axis=1)
        velocity = np.stack([np.full_like(t, v), np.full_like(t, w)], axis=1)
        plans.append(Braking(t, pose, velocity))
    starts = tuple(EVERY_S * i for i in range(PLANS))
    return RecedingPlan(tuple(plans), starts, PLANS - 1, 0, ())


def test_the_plans_in_force_from_a_time_give_the_same_motion_from_then_on():
    receding = _receding()
    for t0 in (-1.0, 0.0, 0.05, 1.0, 1.3 + 1e-12, 3.2, 99.0):
        trimmed = in_force_from(receding, t0)
        assert len(trimmed.plans) == len(trimmed.starts)
        assert trimmed.starts[0] <= max(t0, 0.0)  # the plan in force at t0 is the first kept
        assert len(trimmed.starts) == 1 or trimmed.starts[1] > t0
        times = max(t0, 0.0) + np.linspace(0.0, 2.5, 251)
        assert np.array_equal(trimmed.pose_at(times), receding.pose_at(times))
        assert np.array_equal(trimmed.velocity_at(times), receding.velocity_at(times))


def test_each_piece_the_leader_tracks_holds_the_plans_in_force_then_not_every_earlier_one():
    """Each piece of a replanning leader's tracking once held every plan made before it: at
    10 Hz, 400 plans at the end of a 40 s run, each read at every call (a second of CPU per
    run in masks). It drives the same, bit for bit."""
    receding = _receding()
    scenario = SimpleNamespace(dt=0.01, steps=int(PLANS * EVERY_S / 0.01) + 50)
    pieces = _known_by_then(scenario, receding)  # type: ignore[arg-type]
    assert len(pieces) == PLANS
    assert max(len(piece.plans) for piece, _ in pieces) <= 2  # type: ignore[attr-defined]
    whole = [
        (
            RecedingPlan(receding.plans[: i + 1], receding.starts[: i + 1], i, 0, ()),
            count,
        )
        for i, (_, count) in enumerate(pieces)
    ]
    follow = Tracking((0.0, 0.0, 0.0), 50.0, 2.0, 8.0, Box(0.0, 1.0, 2.0))
    ours, theirs = track(follow, pieces, scenario.dt), track(follow, whole, scenario.dt)
    assert np.array_equal(ours.pose, theirs.pose)
    assert np.array_equal(ours.motion.commands, theirs.motion.commands)


def _observed(scenario, receding: RecedingPlan, extra: float | None = None) -> DrivenLeader:
    """A leader that observed ``receding``'s re-solves as they were made (and at ``extra`` s
    too, where given, as a re-solve that failed while it braked would have it)."""
    leader = DrivenLeader(scenario)
    times = [*receding.starts[1:], *([] if extra is None else [extra])]
    for t in sorted(times):
        known = bisect.bisect_left(receding.starts, t)
        leader(t, RecedingPlan(receding.plans[:known], receding.starts[:known], known - 1, 0, ()))
    return leader


def test_the_tracking_the_observer_drove_is_the_leaders_tracking_bit_for_bit(monkeypatch):
    """The leader was tracked twice: once as its re-solves observed it, then all over again
    for the rollout (a third of a 10 Hz run's CPU outside the solver). The rollout's is now
    the observer's, driven on to the end: the same numbers."""
    text, source = read_scenario_text("crossing_turn")
    scenario = parse_scenario(parse_toml(text, source), source)
    receding = _receding()
    follow = tracking(scenario)
    assert follow is not None
    theirs = track(follow, _known_by_then(scenario, receding), scenario.dt)
    # Mid-piece, a failed re-solve's observation: the drives up to it are the pieces', and on
    # from the tracker as it was then.
    drives = []
    own = Tracker.drive
    monkeypatch.setattr(Tracker, "drive", lambda self, *a: drives.append(a) or own(self, *a))
    for extra, again in ((None, 1), (1.25, PLANS - 12), (0.05, PLANS)):
        leader = _observed(scenario, receding, extra)
        drives.clear()
        ours = leader.tracked(receding, known_pieces(scenario, receding))
        assert len(drives) == again  # the pieces from the first its observer split
        assert ours is not None
        assert np.array_equal(ours.pose, theirs.pose)
        assert np.array_equal(ours.motion.commands, theirs.motion.commands)
        assert (ours.motion.ticks, ours.motion.dt) == (theirs.motion.ticks, theirs.motion.dt)
        assert (ours.position_error, ours.heading_error) == (
            theirs.position_error,
            theirs.heading_error,
        )

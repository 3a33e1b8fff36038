"""The receding plan's motion at given times, read from the plan in force at each: where every
time falls in the last plan (a tracked piece's reference, most of a run's reads) it is that
plan's own, with no pass over the others, bit for bit what the pass over them all gives."""

import numpy as np

from formation.planner.braking import Braking
from formation.planner.receding import InForce, RecedingPlan


def _receding(plans: int) -> RecedingPlan:
    """``plans`` curved motions, one every 0.1 s."""
    t = np.linspace(0.0, 2.0, 41)
    motions: list[InForce] = []
    for i in range(plans):
        v, w = 0.5 + 0.01 * i, 0.2 * np.sin(i)
        pose = np.stack([0.05 * i + v * t, 0.01 * i + 0.1 * t**2, w * t + 0.05 * i], axis=1)
        velocity = np.stack([np.full_like(t, v), np.full_like(t, w)], axis=1)
        motions.append(Braking(t, pose, velocity))
    return RecedingPlan(tuple(motions), tuple(0.1 * i for i in range(plans)), plans - 1, 0, ())


def _each_plan(receding: RecedingPlan, times: np.ndarray, pose: bool) -> np.ndarray:
    """The pass over every plan in force at some of ``times`` (the general case)."""
    which = np.searchsorted(np.asarray(receding.starts), times, side="right") - 1
    out = np.zeros((len(times), 3 if pose else 2))
    for i in np.unique(which[which >= 0]):
        plan, at = receding.plans[i], times[which == i] - receding.starts[i]
        out[which == i] = plan.pose_at(at) if pose else plan.velocity_at(at)
    return out


def test_times_all_in_the_last_plan_read_it_alone_bit_for_bit():
    for count in (1, 2, 7):
        receding = _receding(count)
        last = receding.starts[-1]
        for times in (
            last + np.linspace(0.0, 2.5, 26),
            np.array([last]),  # at its very start
            np.array([last + 0.3, last + 0.01, last + 3.0]),  # unordered, beyond its end
        ):
            pose, velocity = receding.pose_at(times), receding.velocity_at(times)
            assert pose.flags.c_contiguous and velocity.flags.c_contiguous
            assert np.array_equal(pose, _each_plan(receding, times, pose=True))
            assert np.array_equal(velocity, _each_plan(receding, times, pose=False))


def test_a_time_before_the_last_plan_is_read_from_the_plan_in_force_then():
    receding = _receding(5)
    times = np.array([0.45, 0.35, 0.05, 0.41, 0.4])  # the last plan's start, and earlier
    assert np.array_equal(receding.pose_at(times), _each_plan(receding, times, pose=True))
    before = receding.pose_at(np.array([-0.1, 0.2]))
    assert np.array_equal(before[0], np.zeros(3))  # before the first plan: none in force
    assert np.array_equal(before[1], receding.plans[2].pose_at(np.zeros(1))[0])


def test_no_times_give_no_rows():
    assert _receding(3).pose_at(np.zeros(0)).shape == (0, 3)

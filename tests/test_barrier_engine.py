"""The safety filter in the engine: the C driver and the VM filter every robot, the leader
included, equal bit for bit, exact and sampled; where nothing is near it changes nothing."""

from dataclasses import replace

import numpy as np
import pytest

from formation.control import Disc, Follower, Formation, LPsiLaw, SegmentMotion, Simulator
from formation.control.engine.settings import LoopSettings
from formation.control.laws.barrier import SafetyFilter, Status

FORMATION = Formation(
    "A",
    (Follower("B", LPsiLaw("A", 0.6, 2.5)), Follower("C", LPsiLaw("A", 0.6, -2.5))),
    0.15,
    v_max=0.6,
    w_max=1.5,
    a_max=2.0,
    alpha_max=8.0,
)
"""A leader turning in place and reversing its turn: the followers' places swing through
each other's."""
MOTION = SegmentMotion(((1.0, 0.5, 0.0), (1.5, 0.0, 1.5), (1.0, 0.6, -1.5), (1.0, 0.3, 0.0)))
START = [[0, 0, 0], [-0.5, 0.35, 0], [-0.5, -0.35, 0]]
DISC = Disc((1.0, 0.5), 0.2)
FIELDS = ("pose", "control", "nominal", "filtered", "mode", "obstacle")


@pytest.mark.parametrize("rate", [None, 50.0])
def test_c_and_vm_filter_alike(rate):
    settings = LoopSettings(radius=0.15, rate=rate, obstacles=(DISC,))
    a = Simulator(FORMATION, settings, backend="c").run(MOTION, START, 0.01, 450)
    b = Simulator(FORMATION, settings, backend="casadi").run(MOTION, START, 0.01, 450)
    for name in FIELDS:
        np.testing.assert_array_equal(getattr(a, name), getattr(b, name), err_msg=name)
    assert np.any(a.filtered[:, 0] == Status.CHANGED)  # the leader is filtered too
    assert np.any(a.filtered[:, 1:] == Status.CHANGED)
    changed = a.filtered != Status.NOMINAL
    assert np.array_equal(a.control[~changed], a.nominal[~changed])
    assert np.all(np.abs(a.control - a.nominal)[changed].max(axis=-1) > 0)


@pytest.mark.parametrize("rate", [None, 50.0])
def test_c_and_vm_filter_alike_as_a_disc_comes_in_and_out_of_range(rate):
    """With a range, the controller screens by the screen without obstacle rows where it
    senses no disc and by the full one where it does; both ways the VM's, bit for bit."""
    reach = 0.45
    settings = LoopSettings(
        radius=0.15, rate=rate, obstacles=(DISC,), barrier=SafetyFilter(range=reach)
    )
    a = Simulator(FORMATION, settings, backend="c").run(MOTION, START, 0.01, 450)
    b = Simulator(FORMATION, settings, backend="casadi").run(MOTION, START, 0.01, 450)
    for name in FIELDS:
        np.testing.assert_array_equal(getattr(a, name), getattr(b, name), err_msg=name)
    clearance = np.hypot(*(a.pose[..., :2] - DISC.center).T).T - DISC.radius
    assert np.any(clearance < reach - 0.1) and np.any(clearance > reach + 0.1)
    assert np.any(a.filtered == Status.CHANGED)


def _least_gap(trajectory, radius=0.15):
    pose = trajectory.pose
    gaps = [
        np.hypot(*(pose[:, i, :2] - pose[:, j, :2]).T) - 2 * radius
        for i in range(pose.shape[1])
        for j in range(i + 1, pose.shape[1])
    ]
    return float(np.min(gaps))


V = Formation(
    "R1",
    (
        Follower("R2", LPsiLaw("R1", 0.5, 2.5)),
        Follower("R3", LPsiLaw("R1", 0.5, -2.5)),
        Follower("R4", LPsiLaw("R2", 0.5, 2.5)),
        Follower("R5", LPsiLaw("R3", 0.5, -2.5)),
    ),
    0.15,
    v_max=0.6,
    w_max=1.5,
    a_max=2.0,
    alpha_max=8.0,
)
V_START = [[0, 0, 0], [-0.55, 0.3, 0], [-0.55, -0.3, 0], [-1.1, 0.6, 0], [-1.1, -0.6, 0]]
V_MOTION = SegmentMotion(((1.0, 0.5, 0.0), (2.0, 0.0, 1.5), (1.0, 0.6, -1.5), (1.0, 0.3, 0.0)))


@pytest.mark.parametrize("rate", [None, 50.0])
def test_the_filter_keeps_the_robots_apart_where_the_laws_do_not(rate):
    """A V whose leader turns in place: the laws alone overlap robots by over 0.17 m."""
    settings = LoopSettings(radius=0.15, rate=rate)
    off = replace(settings, barrier=SafetyFilter(enabled=False))
    unfiltered = Simulator(V, off).run(V_MOTION, V_START, 0.01, 500)
    filtered = Simulator(V, settings).run(V_MOTION, V_START, 0.01, 500)
    assert _least_gap(unfiltered) < -0.17
    assert _least_gap(filtered) > 0.05
    assert np.all(unfiltered.filtered == Status.NOMINAL)


def test_far_apart_the_filter_changes_nothing_bit_for_bit():
    straight = SegmentMotion(((3.0, 0.4, 0.2),))
    wide = [[0, 0, 0], [-0.55, 0.3, 0], [-0.55, -0.3, 0]]
    on = Simulator(FORMATION, LoopSettings(radius=0.15)).run(straight, wide, 0.01, 300)
    off = LoopSettings(radius=0.15, barrier=SafetyFilter(enabled=False))
    plain = Simulator(FORMATION, off).run(straight, wide, 0.01, 300)
    assert np.all(on.filtered == Status.NOMINAL)
    np.testing.assert_array_equal(on.pose, plain.pose)
    np.testing.assert_array_equal(on.control, plain.control)

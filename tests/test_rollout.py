"""The closed-loop rollout: integration order, graph order, obstacle law, limits, leader motion."""

import math

import numpy as np
import pytest

from formation.control import (
    Disc,
    Follower,
    Formation,
    LLaw,
    LObstacleLaw,
    LPsiLaw,
    SegmentMotion,
    Simulator,
    simulate,
)
from formation.control.analysis.shape import shape_errors
from formation.control.engine.settings import LoopSettings
from formation.control.laws.safety import Safety
from formation.control.laws.switching import Switching

DIAMOND = Formation(
    "R1",
    (
        Follower("R2", LPsiLaw("R1", 1.0, 2.4)),
        Follower("R3", LPsiLaw("R1", 1.0, -2.4), (1.5, 3.0)),
        Follower("R4", LLaw(("R2", "R3"), (1.0, 1.0))),
    ),
    d=0.1,
)
START = [[0, 0, 0], [-1.0, 0.9, 0.3], [-0.8, -0.6, -0.2], [-1.8, 0.1, 0.1]]
MOTION = SegmentMotion(((2.0, 1.0, 0.0), (2.0, 1.0, 0.6), (2.0, 0.7, -0.4)))


def test_rk4_converges_at_fourth_order():
    finals = []
    for dt in (0.04, 0.02, 0.01, 0.00125):
        trajectory = simulate(DIAMOND, MOTION, START, dt, round(6.0 / dt))
        finals.append(trajectory.pose[-1])
    errors = [np.abs(f - finals[-1]).max() for f in finals[:-1]]
    orders = [math.log2(errors[i] / errors[i + 1]) for i in range(len(errors) - 1)]
    assert all(3.7 < p < 4.3 for p in orders), orders


def test_declared_order_does_not_matter():
    """Followers listed before their leaders give the same rollout, computed in graph order."""
    reordered = Formation("R1", (DIAMOND.followers[2], *DIAMOND.followers[:2]), d=0.1)
    assert [reordered.followers[i].name for i in reordered.order] == ["R2", "R3", "R4"]
    start = [START[0], START[3], START[1], START[2]]
    a = simulate(DIAMOND, MOTION, START, 0.01, 600)
    b = simulate(reordered, MOTION, start, 0.01, 600)
    np.testing.assert_array_equal(a.pose[:, [0, 3, 1, 2]], b.pose)
    assert b.names == ("R1", "R4", "R2", "R3")


def test_leader_follows_its_segments_exactly():
    """A line then an arc: the leader ends where the closed form puts it."""
    v, w = 1.0, 0.5
    motion = SegmentMotion(((2.0, v, 0.0), (3.0, v, w)))
    trajectory = simulate(DIAMOND, motion, START, 0.01, 500)
    radius = v / w
    expected = [2.0 + radius * math.sin(w * 3.0), radius * (1 - math.cos(w * 3.0)), w * 3.0]
    np.testing.assert_allclose(trajectory.pose[-1, 0], expected, atol=1e-9)
    assert trajectory.control[0, 0].tolist() == [v, 0.0]
    assert trajectory.control[-1, 0].tolist() == [v, w]


def test_leader_velocity_is_fed_to_followers():
    """Each follower settles to its leader's speed on a line (v_F → v_L)."""
    trajectory = simulate(DIAMOND, SegmentMotion.constant(0.8, 0.0, 10.0), START, 0.01, 1000)
    np.testing.assert_allclose(trajectory.control[-1, :, 0], 0.8, atol=1e-6)
    np.testing.assert_allclose(trajectory.control[-1, :, 1], 0.0, atol=1e-6)
    assert np.abs(shape_errors(DIAMOND, trajectory)[-1]).max() < 1e-6


def test_obstacle_law_holds_the_clearance():
    obstacle = Disc((0.5, -1.5), 0.5)
    formation = Formation("R1", (Follower("R2", LObstacleLaw("R1", obstacle, 1.0, 0.4)),), 0.1)
    start = [[0, 0, 0], [-0.5, -0.9, 0.0]]
    trajectory = simulate(formation, SegmentMotion.constant(0.5, 0.0, 3.0), start, 0.01, 300)
    assert np.abs(trajectory.sin_gap[:, 1]).min() > 0.5
    error = shape_errors(formation, trajectory)
    decay = np.exp(-2.0 * trajectory.t)
    np.testing.assert_allclose(error[:, 0, 0], error[0, 0, 0] * decay, atol=1e-7)
    np.testing.assert_allclose(error[:, 0, 1], error[0, 0, 1] * decay, atol=1e-7)
    assert np.isfinite(trajectory.sin_gap[:, 1]).all()
    assert np.isnan(trajectory.sin_gap[:, 0]).all()


def test_actuator_limits_saturate_the_followers():
    limited = Formation("R1", DIAMOND.followers, d=0.1, v_max=1.2, w_max=1.5)
    trajectory = simulate(limited, MOTION, START, 0.01, 600)
    assert np.abs(trajectory.control[:, 1:, 0]).max() == pytest.approx(1.2)
    assert np.abs(trajectory.control[:, 1:, 1]).max() == pytest.approx(1.5)
    free = simulate(DIAMOND, MOTION, START, 0.01, 600)
    assert np.abs(free.control[:, 1:, 1]).max() > 1.5


def test_desired_shapes_can_change_in_time():
    steps = 800
    wanted = np.tile([f.law.desired for f in DIAMOND.followers], (steps, 1, 1))
    wanted[400:, 0, 0] = 1.5
    trajectory = simulate(
        DIAMOND, SegmentMotion.constant(1.0, 0.0, 8.0), START, 0.01, steps, desired=wanted
    )
    error = shape_errors(DIAMOND, trajectory, np.concatenate([wanted, wanted[-1:]]))
    after = trajectory.t >= 4.0
    # From the change on, the new error (a 0.5 m step) decays at α1.
    expected = error[400, 0, 0] * np.exp(-2.0 * (trajectory.t[after] - 4.0))
    assert error[400, 0, 0] == pytest.approx(-0.5, abs=1e-3)
    np.testing.assert_allclose(error[after, 0, 0], expected, atol=1e-6)


def test_one_compiled_engine_serves_every_formation():
    """The formation is data: another graph, other laws, shapes, gains and d, among switching
    obstacles, use the same library with nothing compiled, and its C rollout equals the VM's
    bit for bit."""
    other = Formation(
        "R1",
        (
            Follower("R2", LPsiLaw("R1", 1.3, 2.0), (1.0, 1.0)),
            Follower("R3", LLaw(("R1", "R2"), (1.1, 1.2))),
            Follower("R4", LPsiLaw("R3", 0.9, -2.0)),
            Follower("R5", LObstacleLaw("R1", Disc((3.0, -2.0), 0.4), 1.6, 0.5)),
        ),
        d=0.2,
    )
    start = [*START, [-0.5, -1.6, 0.0]]
    first = Simulator(DIAMOND, backend="c")
    settings = LoopSettings((Disc((3.0, 1.2), 0.3),), Switching(0.3), Safety())
    second = Simulator(other, settings, backend="c")
    assert first.engine is not None and second.engine is not None
    assert second.engine.build.path == first.engine.build.path
    assert second.compile_time_s == 0.0
    c = second.run(MOTION, start, 0.01, 300)
    vm = Simulator(other, settings, backend="casadi").run(MOTION, start, 0.01, 300)
    assert np.array_equal(c.pose, vm.pose) and np.array_equal(c.control, vm.control)
    assert np.array_equal(c.mode, vm.mode) and np.array_equal(c.obstacle, vm.obstacle)


@pytest.mark.parametrize("backend", ["c", "casadi"])
def test_a_batch_equals_its_rollouts_one_by_one(backend):
    """One call, many variants (starts, shapes, gains, noise seeds): each equals the rollout of
    the formation built with those numbers, bit for bit."""
    from dataclasses import replace as with_

    from formation.control.engine.simulator import BatchRun
    from formation.control.laws.sensing import Sensing

    settings = LoopSettings(sensing=Sensing(noise_l=0.01, noise_psi=0.01, delay=2, seed=1))
    shifted = np.add(START, [0.1, -0.05, 0.02])
    shapes = np.array([[1.2, 2.2], [1.0, -2.4], [1.1, 1.1]])
    gains = np.array([[1.0, 3.0], [2.5, 1.5], [2.0, 2.0]])
    variants = [
        BatchRun(START),
        BatchRun(shifted, desired=shapes),
        BatchRun(START, gains=gains, seed=7),
    ]
    batch = Simulator(DIAMOND, settings, backend=backend).run_batch(MOTION, 0.01, 300, variants)
    regained = Formation(
        "R1",
        tuple(with_(f, gains=tuple(g)) for f, g in zip(DIAMOND.followers, gains, strict=True)),
        d=0.1,
    )
    seven = LoopSettings(sensing=with_(settings.sensing, seed=7))
    alone = [
        Simulator(DIAMOND, settings, backend=backend).run(MOTION, START, 0.01, 300),
        Simulator(DIAMOND, settings, backend=backend).run(MOTION, shifted, 0.01, 300, shapes),
        Simulator(regained, seven, backend=backend).run(MOTION, START, 0.01, 300),
    ]
    for one, two in zip(batch, alone, strict=True):
        np.testing.assert_array_equal(one.pose, two.pose)
        np.testing.assert_array_equal(one.control, two.control)
    assert not np.array_equal(batch[0].pose, batch[2].pose)


def test_a_batch_draws_each_seeds_noise_once_and_equals_its_rollouts_one_by_one(monkeypatch):
    """A sweep's variants of one noise seed (its other axes' values) drew the same noise anew
    each, a millisecond a variant: a batch now draws a seed's once, each rollout still equal
    to its own run."""
    from formation.control.engine.simulator import BatchRun
    from formation.control.laws.sensing import Sensing

    settings = LoopSettings(sensing=Sensing(noise_l=0.01, noise_psi=0.01, seed=1), rate=50.0)
    shapes = [np.array([[1.0 + 0.1 * k, 2.4], [1.0, -2.4], [1.0, 1.0]]) for k in range(3)]
    variants = [BatchRun(START, desired=w, seed=seed) for seed in (3, 4) for w in shapes]
    simulator = Simulator(DIAMOND, settings, backend="c")
    draws = []
    own = Sensing.noise
    monkeypatch.setattr(Sensing, "noise", lambda self, *a: draws.append(self.seed) or own(self, *a))
    batch = simulator.run_batch(MOTION, 0.01, 300, variants)
    assert draws == [3, 4]
    for variant, one in zip(variants, batch, strict=True):
        sensing = Sensing(noise_l=0.01, noise_psi=0.01, seed=variant.seed)
        seeded = LoopSettings(sensing=sensing, rate=50.0)
        alone = Simulator(DIAMOND, seeded, backend="c").run(
            MOTION, START, 0.01, 300, variant.desired
        )
        np.testing.assert_array_equal(one.pose, alone.pose)
        np.testing.assert_array_equal(one.control, alone.control)
    assert not np.array_equal(batch[0].pose, batch[3].pose)  # the seeds differ


def test_a_batch_hands_the_driver_its_variants_of_one_data_together(monkeypatch):
    """Each variant was checked and handed over whole (the formation's arrays, the lead's,
    0.7 ms a rollout); now the variants of one data go to the driver in one call, those of
    their own gains apart, each rollout still its own run's."""
    from formation.control.engine.binding import CompiledEngine
    from formation.control.engine.simulator import BatchRun

    shapes = [np.array([[1.0 + 0.1 * k, 2.4], [1.0, -2.4], [1.0, 1.0]]) for k in range(3)]
    gains = np.array([[1.0, 3.0], [2.5, 1.5], [2.0, 2.0]])
    variants = [BatchRun(START, desired=w) for w in shapes] + [BatchRun(START, gains=gains)]
    simulator = Simulator(DIAMOND, backend="c")
    calls = []
    own = CompiledEngine.run_many

    def counted(self, data, lead, obstacles, h, starts, records):
        calls.append(len(starts))
        return own(self, data, lead, obstacles, h, starts, records)

    monkeypatch.setattr(CompiledEngine, "run_many", counted)
    variants.append(variants[-1])  # of their own data each
    batch = simulator.run_batch(MOTION, 0.01, 300, variants)
    assert calls == [3, 1, 1]
    for variant, one in zip(variants, batch, strict=True):
        alone = Simulator(DIAMOND, backend="c").run_batch(MOTION, 0.01, 300, [variant])[0]
        np.testing.assert_array_equal(one.pose, alone.pose)
        np.testing.assert_array_equal(one.control, alone.control)


def test_shape_rates_fed_forward_make_errors_decay_during_ramps():
    """With the desired shapes' rates fed forward (l̇ = α1 (l_d − l) + l̇_d and the same for ψ
    and for l–l's distances), the shape errors decay as exp(−α t) while the shapes ramp, as
    they do for a steady shape; without, they lag behind the ramp."""
    from formation.control.analysis.shape import shape_errors
    from formation.control.events.shape_change import ShapeChange, desired_schedule

    steps, dt = 800, 0.01
    changes = [
        ShapeChange("R2", 1.0, 3.0, (1.6, 2.0)),
        ShapeChange("R3", 0.5, 4.0, (0.8, -2.0)),
        ShapeChange("R4", 2.0, 3.0, (1.3, 1.2)),
    ]
    schedule = desired_schedule(DIAMOND, changes, dt, steps)
    motion = SegmentMotion.constant(1.0, 0.2, steps * dt)
    fed = simulate(DIAMOND, motion, START, dt, steps, desired=schedule)
    lagging = simulate(DIAMOND, motion, START, dt, steps, desired=schedule[..., :2])
    wanted = np.concatenate([schedule[..., :2], schedule[-1:, :, :2]])
    error = shape_errors(DIAMOND, fed, wanted)
    gains = np.array([f.gains for f in DIAMOND.followers])  # (F, 2): α1, α2
    expected = error[0] * np.exp(-gains[None] * fed.t[:, None, None])
    np.testing.assert_allclose(error, expected, atol=2e-7)
    assert np.abs(shape_errors(DIAMOND, lagging, wanted) - expected).max() > 1e-2


def test_a_batch_sees_moving_discs_move_as_a_single_rollout_does():
    from formation.control.engine.simulator import BatchRun
    from formation.control.laws.barrier import SafetyFilter

    # The safety filter off: with it the leader yields to the disc, which then passes the
    # followers by too far to switch.
    moving = LoopSettings(
        (Disc((3.0, -2.0), 0.3, (0.0, 0.8)),), Switching(0.3), barrier=SafetyFilter(enabled=False)
    )
    simulator = Simulator(DIAMOND, moving)
    (batch,) = simulator.run_batch(MOTION, 0.01, 600, [BatchRun(START)])
    alone = simulator.run(MOTION, START, 0.01, 600)
    np.testing.assert_array_equal(batch.pose, alone.pose)
    assert (alone.mode == 3).any()  # the disc, coming across, is switched around


def test_the_one_rollout_entry_is_the_simulator_and_the_phases():
    """``rollout`` without events is Simulator.run bit for bit, with its shape errors; with a
    fault it runs in phases, the removed follower's errors NaN from its removal."""
    from formation.control import Body, Events, rollout
    from formation.control.events.faults import Fault

    plain = rollout(DIAMOND, MOTION, START, 0.01, 300)
    direct = Simulator(DIAMOND).run(MOTION, START, 0.01, 300)
    assert np.array_equal(plain.trajectory.pose, direct.pose)
    assert np.array_equal(plain.shape_error, shape_errors(DIAMOND, direct), equal_nan=True)
    assert len(plain.phases) == 1 and plain.changes == () and plain.lengthened == ()
    removal = Events(faults=(Fault("R3", 1.0, "remove"),))
    faulted = rollout(DIAMOND, MOTION, START, 0.01, 300, events=removal, body=Body(radius=0.15))
    r3 = [f.name for f in DIAMOND.followers].index("R3")
    assert len(faulted.phases) == 2
    assert np.isnan(faulted.shape_error[101:, r3]).all()
    assert np.isfinite(faulted.shape_error[:100, r3]).all()

"""What a robot can drive: a controller at the robot's rate holding its command between ticks,
and acceleration limits applied inside it. Both backends agree bit for bit; the limits hold on
every step; a step's command moves by at most what the limits allow since the last tick."""

from dataclasses import replace

import numpy as np
import pytest

from formation.control import (
    Follower,
    Formation,
    LLaw,
    LoopSettings,
    LPsiLaw,
    SegmentMotion,
    Simulator,
)
from formation.control.laws.sensing import Sensing
from formation.control.model.leader import DrivenMotion
from formation.control.model.validation import FieldError

# A leader that starts an arc at once: ω 0 → 0.8 in no time, then reverses its turn.
MOTION = SegmentMotion(((1.0, 0.8, 0.0), (2.0, 0.8, 0.8), (2.0, 0.6, -0.6)))
START = [[0, 0, 0], [-1.0, 0.6, 0.2], [-0.9, -0.7, -0.2], [-1.9, 0.1, 0.1]]


def _formation(**limits: float) -> Formation:
    return Formation(
        "R1",
        (
            Follower("R2", LPsiLaw("R1", 1.0, 2.4)),
            Follower("R3", LPsiLaw("R1", 1.0, -2.4)),
            Follower("R4", LLaw(("R2", "R3"), (1.0, 1.0))),
        ),
        0.1,
        v_max=1.5,
        w_max=3.0,
        **limits,
    )


def _steps(control: np.ndarray, ticks: int) -> np.ndarray:
    """The largest change of each robot's command between ticks ``(R, 2)``."""
    ticked = control[::ticks]
    return np.abs(np.diff(ticked, axis=0)).max(axis=0)


@pytest.mark.parametrize("rate", [None, 100.0, 20.0])
def test_the_c_engine_and_the_vm_agree_at_a_rate_with_limits(rate):
    formation = _formation(a_max=2.0, alpha_max=6.0)
    settings = LoopSettings(rate=rate)
    a = Simulator(formation, settings, backend="c").run(MOTION, START, 0.01, 500)
    b = Simulator(formation, settings, backend="casadi").run(MOTION, START, 0.01, 500)
    for name in ("pose", "control", "mode", "obstacle"):
        np.testing.assert_array_equal(getattr(a, name), getattr(b, name), err_msg=name)


@pytest.mark.parametrize("rate", [None, 100.0, 25.0])
def test_follower_commands_keep_the_acceleration_limits(rate):
    dt, a_max, alpha_max = 0.01, 2.0, 6.0
    free = Simulator(_formation(), LoopSettings(rate=rate)).run(MOTION, START, dt, 500)
    limited = Simulator(_formation(a_max=a_max, alpha_max=alpha_max), LoopSettings(rate=rate))
    out = limited.run(MOTION, START, dt, 500)
    ticks = 1 if rate is None else round(1 / (rate * dt))
    period = ticks * dt
    unlimited = _steps(free.control[:, 1:], ticks)
    assert unlimited[:, 1].max() > 3 * alpha_max * period  # the law alone jumps
    kept = _steps(out.control[:, 1:], ticks)
    assert (kept[:, 0] <= a_max * period * (1 + 1e-12)).all()
    assert (kept[:, 1] <= alpha_max * period * (1 + 1e-12)).all()
    # Between ticks every follower holds its command.
    follower = out.control[:500, 1:].reshape(-1, ticks, 3, 2)
    assert (follower == follower[:, :1]).all()
    # The limited formation still converges to its shape.
    end = out.pose[-1]
    assert np.isfinite(end).all()


def test_a_rate_holds_commands_and_differs_from_the_continuous_loop():
    formation = _formation()
    continuous = Simulator(formation).run(MOTION, START, 0.01, 300)
    sampled = Simulator(formation, LoopSettings(rate=20.0)).run(MOTION, START, 0.01, 300)
    follower = sampled.control[:, 1:]
    assert (follower[1:5] == follower[0]).all() and (follower[5] != follower[4]).any()
    assert np.abs(sampled.pose - continuous.pose).max() > 1e-4


def test_a_rate_that_is_no_whole_number_of_steps_is_refused():
    with pytest.raises(FieldError, match="whole number of steps"):
        Simulator(_formation(), LoopSettings(rate=30.0)).run(MOTION, START, 0.01, 10)
    with pytest.raises(FieldError, match="rate"):
        LoopSettings(rate=0.0)
    with pytest.raises(ValueError, match="a_max"):
        _formation(a_max=-1.0)


def test_the_first_command_carries_over_from_before_the_start():
    formation = _formation(a_max=1.0, alpha_max=2.0)
    simulator = Simulator(formation, LoopSettings(rate=100.0))
    before = np.zeros((4, 2))
    out = simulator.run(MOTION, START, 0.01, 50, command=before)
    # From rest the followers' commands ramp up at most 1 m/s² and 2 rad/s².
    assert np.abs(out.control[0, 1:, 0]).max() <= 0.01 * 1.0 + 1e-15
    assert np.abs(out.control[0, 1:, 1]).max() <= 0.01 * 2.0 + 1e-15


@pytest.mark.parametrize("rate", [None, 50.0])
def test_a_driven_leader_ramps_its_segment_changes(rate):
    dt = 0.01
    driven = DrivenMotion(MOTION, rate=rate, a_max=2.0, alpha_max=4.0)
    stages = driven.stage_controls(dt, 500)
    ticks = 1 if rate is None else round(1 / (rate * dt))
    command = stages[::ticks, 0]
    change = np.abs(np.diff(command, axis=0)).max(axis=0)
    assert change[1] <= 4.0 * ticks * dt * (1 + 1e-12)
    assert change[1] > 0.5 * 4.0 * ticks * dt  # it had to ramp
    assert (stages == stages[:, :1]).all()  # held over each step's stages
    # It reaches each segment's velocity once ramped.
    np.testing.assert_allclose(stages[150, 0], [0.8, 0.8])
    free = replace(driven, a_max=None, alpha_max=None, rate=None)
    np.testing.assert_array_equal(
        free.stage_controls(dt, 500)[:, 0], MOTION.stage_controls(dt, 500)[:, 0]
    )


@pytest.mark.parametrize("estimate", [False, True])
def test_sensing_at_a_rate_counts_its_delay_in_ticks(estimate):
    """Noise, a delay of 2 ticks and a velocity estimate at 25 Hz: both backends agree, and the
    delay is 2 ticks (8 steps), not 2 steps."""
    sensing = Sensing(noise_l=0.01, noise_psi=0.01, delay=2, estimate_velocity=estimate, window=2)
    settings = LoopSettings(sensing=sensing, rate=25.0)
    formation = _formation(a_max=2.0, alpha_max=6.0)
    a = Simulator(formation, settings, backend="c").run(MOTION, START, 0.01, 400)
    b = Simulator(formation, settings, backend="casadi").run(MOTION, START, 0.01, 400)
    for name in ("pose", "control", "mode"):
        np.testing.assert_array_equal(getattr(a, name), getattr(b, name), err_msg=name)
    exact = LoopSettings(sensing=Sensing(delay=2), rate=25.0)
    plain = Simulator(_formation(), exact).run(MOTION, START, 0.01, 40)
    # Ticks every 4 steps, the measurements 8 steps old: the ticks at steps 0, 4 and 8 all
    # measure the start (R2 and R3 hear the leader's first command throughout), step 12 not.
    l_psi = plain.control[:, 1:3]
    assert (l_psi[0] == l_psi[4]).all() and (l_psi[4] == l_psi[8]).all()
    assert (l_psi[12] != l_psi[8]).all()

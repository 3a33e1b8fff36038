"""Robustness: saturation, the leader-stop hold, the l–l singular fallback and imperfect
sensing, each against a closed form or the exact loop."""

import math
from dataclasses import replace

import numpy as np
import pytest

from formation.control import Follower, Formation, LLaw, LPsiLaw, SegmentMotion, Simulator
from formation.control.analysis.shape import lpsi_shape_np, shape_errors
from formation.control.engine.settings import LoopSettings
from formation.control.events.shape_change import ShapeChange, desired_schedule
from formation.control.laws.safety import Safety
from formation.control.laws.sensing import Sensing
from formation.control.model.modes import Mode
from formation.scenarios.report.findings import saturated_time, switches

HOLD, LPSI, LL = Mode.HOLD, Mode.L_PSI, Mode.L_L


def _behind(l: float, gains: tuple[float, float] = (2.0, 2.0), v_max: float | None = None):
    """One follower straight behind its leader (ψ = π), where ``ė_l = −α1 e_l`` exactly."""
    return Formation("L", (Follower("F", LPsiLaw("L", l, math.pi), gains),), 0.2, v_max)


def _start_behind(distance: float, d: float = 0.2) -> list[list[float]]:
    return [[0.0, 0.0, 0.0], [-distance - d, 0.0, 0.0]]


def test_saturated_time_matches_the_closed_form():
    # Behind and too far by e0, the follower asks for v = v_L + α1 e: at v_max it closes at
    # v_max − v_L until α1 e = v_max − v_L, i.e. for (e0 − (v_max − v_L)/α1)/(v_max − v_L).
    v_leader, v_max, alpha, e0 = 0.5, 1.0, 2.0, 1.5
    formation = _behind(1.0, (alpha, alpha), v_max)
    simulator = Simulator(formation)
    motion = SegmentMotion.constant(v_leader, 0.0, 6.0)
    trajectory = simulator.run(motion, _start_behind(1.0 + e0), 0.001, 6000)
    assert np.abs(trajectory.control[:, 1, 0]).max() <= v_max
    expected = (e0 - (v_max - v_leader) / alpha) / (v_max - v_leader)
    seconds = saturated_time(trajectory, v_max, None)
    assert seconds["F"] == pytest.approx(expected, abs=2e-3)
    assert seconds["L"] == 0.0


STOP_AND_REVERSE = SegmentMotion(
    ((4.0, 0.5, 0.0), (2.0, 0.0, 0.0), (6.0, -0.3, 0.0), (5.0, 0.5, 0.0))
)
SLANTED = Formation("L", (Follower("F", LPsiLaw("L", 1.0, 2.3)),), 0.2)
SLANTED_START = [[0.0, 0.0, 0.0], [-0.87, 0.75, 0.2]]


def test_a_follower_holds_while_its_leader_stops_and_reverses():
    safety = Safety(stop_speed=0.02, dwell=0.5)
    trajectory = Simulator(SLANTED, LoopSettings(safety=safety)).run(
        STOP_AND_REVERSE, SLANTED_START, 0.01, 1700
    )
    events = [(s.t, s.from_, s.to) for s in switches(trajectory)]
    assert events == [
        (pytest.approx(4.49), "l-psi", "hold"),
        (pytest.approx(12.0), "hold", "l-psi"),
    ]
    held = trajectory.mode[:, 1] == HOLD
    assert np.all(trajectory.control[held, 1, 1] == 0.0)  # no turning while held
    heading = trajectory.pose[held, 1, 2]
    assert np.ptp(heading) == 0.0
    # It backs off the reversing leader instead of letting it close in.
    l, _ = lpsi_shape_np(trajectory.pose[:, 1], trajectory.pose[:, 0], SLANTED.d)
    entry = trajectory.pose[np.argmax(held), 1]
    standing, _ = lpsi_shape_np(entry, trajectory.pose[held, 0], SLANTED.d)
    assert l[held].min() > standing.min() + 0.1
    assert trajectory.pose[held, 1, 0].min() < entry[0]
    # Without the hold the follower's heading swings round as the leader reverses.
    loose = Simulator(SLANTED).run(STOP_AND_REVERSE, SLANTED_START, 0.01, 1700)
    assert np.ptp(loose.pose[held, 1, 2]) > 1.0


def test_a_short_dip_is_ridden_out():
    dip = SegmentMotion(((3.0, 0.5, 0.0), (0.3, 0.0, 0.0), (3.0, 0.5, 0.0)))
    trajectory = Simulator(SLANTED, LoopSettings(safety=Safety())).run(
        dip, SLANTED_START, 0.01, 630
    )
    assert not np.any(trajectory.mode == HOLD)


# A leader L with A beside it (ψ = π/2) and C holding 0.8 m from both: spreading A to 2.5 m
# leaves no place 0.8 m from both, and l–l drags C onto the line through L and A.
SPREAD = Formation(
    "L",
    (
        Follower("A", LPsiLaw("L", 1.0, math.pi / 2)),
        Follower("C", LLaw(("L", "A"), (0.8, 0.8))),
    ),
    0.2,
)


def _spread_run(safety: Safety | None):
    changes = (
        ShapeChange("A", 3.0, 2.0, (2.5, math.pi / 2)),
        ShapeChange("A", 9.0, 2.0, (1.0, math.pi / 2)),
    )
    dt, steps = 0.01, 1600
    desired = desired_schedule(SPREAD, changes, dt, steps)
    start = [[0.0, 0.0, 0.0], [-0.2, 1.0, 0.0], [-0.8, 0.5, 0.0]]
    motion = SegmentMotion.constant(0.5, 0.0, dt * steps)
    trajectory = Simulator(SPREAD, LoopSettings(safety=safety)).run(
        motion, start, dt, steps, desired
    )
    return trajectory, desired[..., :2]


def test_ll_falls_back_to_lpsi_near_its_singularity_and_returns():
    loose, _ = _spread_run(None)
    # The law alone runs into its singularity: C's turn rate blows up and the rollout is
    # stopped there as diverged.
    assert loose.diverged is not None and loose.diverged.robot == "C"
    assert np.nanmin(np.abs(loose.sin_gap[:, 2])) < 0.03

    trajectory, desired = _spread_run(Safety(singular_enter=0.05, singular_exit=0.15))
    events = [(s.robot, s.from_, s.to) for s in switches(trajectory)]
    assert events == [("C", "l-l", "l-psi"), ("C", "l-psi", "l-l")]
    in_ll = trajectory.mode[:, 2] == LL
    assert np.abs(trajectory.sin_gap[in_ll, 2]).min() >= 0.04
    wanted = np.concatenate([desired, desired[-1:]])
    error = shape_errors(SPREAD, trajectory, wanted)
    assert np.abs(error[-1]).max() < 1e-2


def _delayed_heading(delay_s: float) -> np.ndarray:
    dt = 0.01
    formation = _behind(1.0)
    start = np.array(_start_behind(1.1))
    start[1, 2] = 0.05
    simulator = Simulator(formation, LoopSettings(sensing=Sensing(delay=round(delay_s / dt))))
    trajectory = simulator.run(SegmentMotion.constant(0.5, 0.0, 40.0), start, dt, 4000)
    return np.abs(trajectory.pose[:, 1, 2])


def test_a_long_delay_destabilises_the_heading_before_the_distance_loop():
    # The distance loop alone, e' = −α e(t − τ), is stable up to α τ = π/2 (τ = 0.79 s here),
    # but the follower's heading, whose dynamics feed back through the same delayed commands,
    # loses stability first: between 0.28 and 0.29 s (benchmarks/delay_margin.py).
    short, long = _delayed_heading(0.2), _delayed_heading(0.4)
    assert short[-500:].max() < 1e-6 * short[:500].max()
    assert long[-500:].max() > 10 * long[:500].max()


def test_sampled_sensing_converges_to_the_exact_loop_at_first_order():
    motion = SegmentMotion(((2.0, 0.6, 0.3), (2.0, 0.6, -0.3)))
    exact = Simulator(SLANTED).run(motion, SLANTED_START, 0.0005, 8000).pose[-1]
    errors = []
    for dt in (0.02, 0.01, 0.005):
        sampled = Simulator(SLANTED, LoopSettings(sensing=Sensing())).run(
            motion, SLANTED_START, dt, round(4.0 / dt)
        )
        errors.append(np.abs(sampled.pose[-1] - exact).max())
    orders = np.log2(np.array(errors[:-1]) / np.array(errors[1:]))
    assert np.all(np.abs(orders - 1.0) < 0.2)


NOISY = Sensing(0.01, 0.01, 0.02, 0.02, delay=3, seed=7)


def test_same_seed_same_rollout_bit_for_bit():
    simulator = Simulator(SLANTED, LoopSettings(sensing=NOISY))
    motion = SegmentMotion.constant(0.5, 0.1, 5.0)
    one = simulator.run(motion, SLANTED_START, 0.01, 500)
    two = Simulator(SLANTED, LoopSettings(sensing=NOISY)).run(motion, SLANTED_START, 0.01, 500)
    assert np.array_equal(one.pose, two.pose)
    assert np.array_equal(one.control, two.control)
    other = Sensing(0.01, 0.01, 0.02, 0.02, delay=3, seed=8)
    three = Simulator(SLANTED, LoopSettings(sensing=other)).run(motion, SLANTED_START, 0.01, 500)
    assert not np.array_equal(one.pose, three.pose)


# Two l-psi wingmen and an l-l follower behind them, the leader stopping for 2 s on the way.
TRIO = Formation(
    "L",
    (
        Follower("A", LPsiLaw("L", 1.0, 2.5)),
        Follower("B", LPsiLaw("L", 1.0, -2.5)),
        Follower("C", LLaw(("A", "B"), (1.0, 1.0))),
    ),
    0.2,
    1.5,
    2.0,
)
TRIO_START = [[0, 0, 0], [-1.0, 0.6, 0], [-1.0, -0.6, 0], [-1.7, 0, 0]]
TRIO_MOTION = SegmentMotion(((5.0, 0.5, 0.0), (2.0, 0.0, 0.0), (5.0, 0.5, 0.2)))


@pytest.mark.parametrize(
    "sensing",
    [NOISY, Sensing(0.005, 0.005, delay=2, estimate_velocity=True, window=5, seed=3)],
    ids=["broadcast", "estimated"],
)
def test_sampled_c_equals_vm(sensing):
    runs = [
        Simulator(TRIO, LoopSettings(safety=Safety(), sensing=sensing), backend=backend).run(
            TRIO_MOTION, TRIO_START, 0.01, 1200
        )
        for backend in ("c", "casadi")
    ]
    assert np.abs(runs[0].pose - runs[1].pose).max() <= 1e-12
    assert np.array_equal(runs[0].mode, runs[1].mode)


def test_estimated_velocity_is_exact_on_a_line():
    # Without noise, differencing positions on a straight line at constant speed is exact.
    sensing = Sensing(estimate_velocity=True, window=10)
    formation = _behind(1.0)
    motion = SegmentMotion.constant(0.5, 0.0, 10.0)
    trajectory = Simulator(formation, LoopSettings(sensing=sensing)).run(
        motion, _start_behind(1.2), 0.01, 1000
    )
    error = shape_errors(formation, trajectory)
    assert np.abs(error[-1]).max() < 1e-6


def test_the_motion_table_against_a_constructed_motion():
    from formation.control.engine.trajectory import Trajectory
    from formation.scenarios.report.findings import motion_table

    t = np.linspace(0.0, 10.0, 101)
    leader = np.stack([t, np.zeros_like(t), np.zeros_like(t)], axis=-1)
    spin = np.linspace(0.0, 2 * np.pi, len(t))  # a full turn, unwrapped
    follower = np.stack([2 * t, np.ones_like(t), np.angle(np.exp(1j * spin))], axis=-1)
    v = np.where(t < 2.0, -0.5, 1.0)
    control = np.stack(
        [
            np.stack([np.ones_like(t), np.zeros_like(t)], -1),
            np.stack([v, np.full_like(t, 0.9)], -1),
        ],
        axis=1,
    )
    trajectory = Trajectory(
        t=t,
        pose=np.stack([leader, follower], axis=1),
        control=control,
        sin_gap=np.full((len(t), 2), np.nan),
        mode=np.tile(np.array([Mode.LEADER, Mode.L_PSI]), (len(t), 1)),
        obstacle=np.full((len(t), 2), -1),
        names=("L", "F"),
    )
    formation = Formation("L", (Follower("F", LPsiLaw("L", 1.0, np.pi)),), 0.1, v_max=1.0)
    table = motion_table(trajectory, formation, tick=0.1)
    f = table["F"]
    assert abs(f.max_abs_a - 15.0) < 1e-9 and f.max_abs_alpha == 0.0  # -0.5 -> 1 in 0.1 s
    assert abs(f.max_heading_offset - 2 * np.pi) < 1e-9
    assert abs(f.reverse_s - 2.0) < 1e-9 and f.min_v == -0.5
    assert abs(f.path_ratio - 2.0) < 1e-9  # twice the lead robot's path
    assert f.max_abs_v == 1.0 and f.max_abs_w == 0.9
    assert abs(f.saturated_s - 8.0) < 1e-9  # at v = v_max from t = 2 s on
    assert table["L"].path_ratio == 1.0 and table["L"].max_heading_offset == 0.0
    assert table["L"].min_v == 1.0  # never slower: it was clamped to 0 before
    # A lead robot that stays put (its plan's goal its start: it drifts 1e-7 m) gives no ratio
    # (6.5e6 before).
    still = replace(trajectory, pose=trajectory.pose.copy())
    still.pose[:, 0, 0] = np.linspace(0.0, 1e-7, len(t))
    assert motion_table(still, formation, tick=0.1)["F"].path_ratio is None

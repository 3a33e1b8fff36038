"""The paper's propositions reproduced by the rollout against their closed forms."""

import math

import numpy as np
import pytest

from formation.control import Follower, Formation, LLaw, LPsiLaw, SegmentMotion, simulate
from formation.control.analysis.analytic import (
    line_heading,
    lpsi_circle_equilibrium,
    lpsi_circle_offset,
)
from formation.control.analysis.shape import lpsi_shape_np, shape_errors, shape_values
from formation.control.model.unicycle import wrap_angle_np

TOL = 1e-4


def _at_shape(leader, l, psi, d, theta):
    """Pose of a follower whose castor sits at (l, ψ) from ``leader``, heading ``theta``."""
    bearing = leader[2] + psi
    cx, cy = leader[0] + l * math.cos(bearing), leader[1] + l * math.sin(bearing)
    return [cx - d * math.cos(theta), cy - d * math.sin(theta), theta]


def _pair(l, psi, d, gains=(2.0, 2.0)):
    return Formation("L", (Follower("F", LPsiLaw("L", l, psi), gains),), d)


# (v, w, l, psi, d, delta0): leader on a circle, the follower at its shape from t = 0.
CIRCLES = [
    (1.0, 0.3, 1.0, 2.5, 0.1, 0.4),
    (0.5, -0.2, 0.8, -2.0, 0.2, -0.6),
    (1.5, 0.5, 1.5, math.pi, 0.15, 1.0),
    (0.8, 0.4, 1.2, 1.2, 0.3, -1.2),
]


@pytest.mark.parametrize(("v", "w", "l", "psi", "d", "delta0"), CIRCLES)
def test_proposition1_heading_on_a_circle(v, w, l, psi, d, delta0):
    """θ_L − θ_F follows Remark 1's closed form and settles at the corrected equilibrium."""
    formation = _pair(l, psi, d)
    leader = [0.0, 0.0, 0.0]
    start = [leader, _at_shape(leader, l, psi, d, -delta0)]
    trajectory = simulate(
        formation, SegmentMotion.constant(v, w, 30.0), start, 0.01, 3000, backend="casadi"
    )
    delta = wrap_angle_np(trajectory.pose[:, 0, 2] - trajectory.pose[:, 1, 2])
    predicted = lpsi_circle_offset(trajectory.t, delta0, v, w, l, psi, d)
    assert np.abs(wrap_angle_np(delta - predicted)).max() < TOL
    equilibrium = lpsi_circle_equilibrium(v, w, l, psi, d)
    assert abs(wrap_angle_np(delta[-1] - equilibrium)) < TOL
    assert np.abs(shape_errors(formation, trajectory)).max() < 1e-6


@pytest.mark.parametrize(("v", "w", "l", "psi", "d", "delta0"), CIRCLES)
def test_proposition1_equilibrium_from_off_shape_start(v, w, l, psi, d, delta0):
    """Starting off the shape, the follower still settles at the corrected equilibrium."""
    formation = _pair(l, psi, d)
    leader = [0.0, 0.0, 0.0]
    start = [leader, _at_shape(leader, 1.2 * l, psi - 0.2, d, -delta0 / 2)]
    trajectory = simulate(
        formation, SegmentMotion.constant(v, w, 40.0), start, 0.01, 4000, backend="casadi"
    )
    delta = wrap_angle_np(trajectory.pose[-1, 0, 2] - trajectory.pose[-1, 1, 2])
    assert abs(wrap_angle_np(delta - lpsi_circle_equilibrium(v, w, l, psi, d))) < TOL


def _printed_equilibrium(v, w, l, psi, d):
    """Proposition 1 as printed: β1, β2 with + K1 sin ψ and δ_e = −ψ + β2 + arccos(K2/β1)."""
    beta1 = math.hypot((w * l + v * math.sin(psi)) / d, v * math.cos(psi) / d)
    beta2 = math.atan(v * math.cos(psi) / (w * l + v * math.sin(psi)))
    return -psi + beta2 + math.acos(w / beta1)


def test_printed_proposition1_is_not_where_the_follower_settles():
    v, w, l, psi, d, delta0 = CIRCLES[0]
    formation = _pair(l, psi, d)
    start = [[0, 0, 0], _at_shape([0, 0, 0], l, psi, d, -delta0)]
    trajectory = simulate(
        formation, SegmentMotion.constant(v, w, 30.0), start, 0.01, 3000, backend="casadi"
    )
    delta = wrap_angle_np(trajectory.pose[-1, 0, 2] - trajectory.pose[-1, 1, 2])
    assert abs(wrap_angle_np(delta - _printed_equilibrium(v, w, l, psi, d))) > 0.1


def test_the_other_root_is_an_unstable_equilibrium():
    """δ + ψ − β2 = +arccos(K2/β1) is an equilibrium too, but a small push leaves it."""
    v, w, l, psi, d, _ = CIRCLES[0]
    a, b = (l * w - v * math.sin(psi)) / d, v * math.cos(psi) / d
    beta1, beta2 = math.hypot(a, b), math.atan2(b, a)
    unstable = beta2 - psi + math.acos(w / beta1)
    formation = _pair(l, psi, d)
    for push in (0.0, 1e-3):
        start = [[0, 0, 0], _at_shape([0, 0, 0], l, psi, d, -(unstable + push))]
        trajectory = simulate(
            formation, SegmentMotion.constant(v, w, 1.0), start, 0.01, 100, backend="casadi"
        )
        delta = wrap_angle_np(trajectory.pose[-1, 0, 2] - trajectory.pose[-1, 1, 2])
        drift = abs(wrap_angle_np(delta - unstable))
        if push == 0.0:
            assert drift < TOL
        else:
            assert drift > 0.1


@pytest.mark.parametrize(
    ("v", "l", "psi", "d", "theta_leader", "theta0"),
    [
        (1.0, 1.0, 2.5, 0.1, 0.0, 0.8),
        (0.5, 0.7, -2.0, 0.2, 1.0, -0.5),
        (2.0, 1.5, math.pi, 0.3, -2.5, 2.5),
    ],
)
def test_corollary2_heading_on_a_line(v, l, psi, d, theta_leader, theta0):
    formation = _pair(l, psi, d)
    leader = [1.0, -2.0, theta_leader]
    start = [leader, _at_shape(leader, l, psi, d, theta0)]
    trajectory = simulate(
        formation, SegmentMotion.constant(v, 0.0, 10.0), start, 0.01, 1000, backend="casadi"
    )
    predicted = line_heading(trajectory.t, theta_leader, theta0, v, d)
    assert np.abs(wrap_angle_np(trajectory.pose[:, 1, 2] - predicted)).max() < TOL


@pytest.mark.parametrize(
    ("v", "l", "d", "theta0", "theta3"),
    [
        (1.0, (1.0, 1.0), 0.1, 0.0, 0.6),
        (0.6, (1.2, 0.9), 0.2, 0.7, -0.4),
        (1.5, (1.0, 1.4), 0.25, -1.0, 0.3),
    ],
)
def test_proposition3_ll_behind_parallel_leaders(v, l, d, theta0, theta3):
    """Two leaders on parallel lines at speed K (R2 holds its shape to R1 heading θ0): the l–l
    follower's heading obeys θ̇3 = (K/d) sin(θ0 − θ3) and its bearings stay constant."""
    leader = [0.0, 0.0, theta0]
    second = _at_shape(leader, 1.0, -math.pi / 2, d, theta0)
    # The follower's castor at distances l1, l2 from both leaders' axle centres, behind them.
    p1, p2 = np.array(leader[:2]), np.array(second[:2])
    base = np.linalg.norm(p2 - p1)
    along = (l[0] ** 2 - l[1] ** 2 + base**2) / (2 * base)
    across = math.sqrt(l[0] ** 2 - along**2)
    unit = (p2 - p1) / base
    normal = np.array([unit[1], -unit[0]])
    c = (
        p1
        + along * unit
        + across * normal * np.sign(normal @ [-math.cos(theta0), -math.sin(theta0)])
    )
    third = [c[0] - d * math.cos(theta3), c[1] - d * math.sin(theta3), theta3]
    formation = Formation(
        "R1",
        (Follower("R2", LPsiLaw("R1", 1.0, -math.pi / 2)), Follower("R3", LLaw(("R1", "R2"), l))),
        d,
    )
    trajectory = simulate(
        formation,
        SegmentMotion.constant(v, 0.0, 8.0),
        [leader, second, third],
        0.01,
        800,
        backend="casadi",
    )
    predicted = line_heading(trajectory.t, theta0, theta3, v, d)
    assert np.abs(wrap_angle_np(trajectory.pose[:, 2, 2] - predicted)).max() < TOL
    # ψ13 and ψ23: bearings of R3's castor from R1 and R2 stay constant.
    for lead in (0, 1):
        _, bearing = lpsi_shape_np(trajectory.pose[:, 2], trajectory.pose[:, lead], d)
        assert np.ptp(bearing) < 1e-6
    assert np.abs(shape_values(formation, trajectory)[:, 1] - l).max() < 1e-6


@pytest.mark.parametrize("gains", [(1.0, 3.0), (2.5, 0.5)])
def test_shape_errors_decay_at_the_gain_rates(gains):
    """l(t) − l_d = (l(0) − l_d) e^{−α1 t} and ψ(t) − ψ_d = (ψ(0) − ψ_d) e^{−α2 t}."""
    l, psi, d = 1.0, 2.4, 0.1
    formation = _pair(l, psi, d, gains)
    start = [[0, 0, 0], _at_shape([0, 0, 0], 1.3, 2.7, d, 0.2)]
    motion = SegmentMotion(((2.0, 1.0, 0.0), (2.0, 0.8, 0.4), (2.0, 1.2, -0.3)))
    trajectory = simulate(formation, motion, start, 0.005, 1200, backend="casadi")
    error = shape_errors(formation, trajectory)
    np.testing.assert_allclose(error[:, 0, 0], 0.3 * np.exp(-gains[0] * trajectory.t), atol=1e-8)
    np.testing.assert_allclose(error[:, 0, 1], 0.3 * np.exp(-gains[1] * trajectory.t), atol=1e-8)


def test_no_equilibrium_when_beta1_is_below_the_turn_rate():
    """β1² > K2² does not follow from l > d (README, correction 3): the library refuses."""
    l, d, w, psi = 1.0, 0.1, 0.5, 1.5
    v = l * w / math.sin(psi)
    with pytest.raises(ValueError, match="no equilibrium"):
        lpsi_circle_equilibrium(v, w, l, psi, d)
    with pytest.raises(ValueError, match="no equilibrium"):
        lpsi_circle_offset([0.0, 1.0], 0.0, v, w, l, psi, d)

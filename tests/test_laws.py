"""The laws against the geometry they come from and against the paper's printed forms."""

import casadi as ca
import numpy as np
import pytest
import reference

from formation.control.laws.ll import ll_function, ll_obstacle_control
from formation.control.laws.lpsi import lpsi_function, lpsi_shape
from formation.control.model.unicycle import castor, unicycle_rhs

RNG = np.random.default_rng(7)


def _random_pair(rng, spread=3.0):
    leader = np.array([*rng.uniform(-spread, spread, 2), rng.uniform(-np.pi, np.pi)])
    follower = np.array([*rng.uniform(-spread, spread, 2), rng.uniform(-np.pi, np.pi)])
    return follower, leader


def _shape_rates():
    """(l, ψ) of the geometry c_f = p_L + l e(θ_L + ψ) and their exact time derivatives."""
    pf, pl = ca.SX.sym("pf", 3), ca.SX.sym("pl", 3)
    uf, ul = ca.SX.sym("uf", 2), ca.SX.sym("ul", 2)
    d = ca.SX.sym("d")
    r = castor(pf, d) - pl[:2]
    length = ca.sqrt(ca.dot(r, r))
    bearing = ca.atan2(r[1], r[0]) - pl[2]
    state = ca.vertcat(pf, pl)
    rate = ca.vertcat(unicycle_rhs(pf, uf), unicycle_rhs(pl, ul))
    shape = ca.vertcat(length, bearing)
    return ca.Function("rates", [pf, pl, uf, ul, d], [shape, ca.jtimes(shape, state, rate)])


def test_eq2_and_eq6_follow_from_the_geometry():
    """l̇ and ψ̇ differentiated from the castor geometry equal eq. (2) (and so eq. (6), which
    is eq. (2)'s first line for each leader)."""
    rates = _shape_rates()
    for _ in range(200):
        pf, pl = _random_pair(RNG)
        uf, ul, d = RNG.normal(size=2), RNG.normal(size=2), RNG.uniform(0.05, 0.5)
        (length, _), (l_dot, psi_dot) = (np.asarray(a).ravel() for a in rates(pf, pl, uf, ul, d))
        l_ref, psi_ref, gamma = reference.shape(pf, pl, d)
        assert length == pytest.approx(l_ref, rel=1e-12)
        expected = reference.eq2_rates(l_ref, psi_ref, gamma, ul[0], ul[1], uf[0], uf[1], d)
        assert l_dot == pytest.approx(expected[0], rel=1e-9, abs=1e-12)
        assert psi_dot == pytest.approx(expected[1], rel=1e-9, abs=1e-12)


def test_lpsi_closed_loop_is_linear():
    """Under the l–ψ law, l̇ = α1 (l_d − l) and ψ̇ = α2 (ψ_d − ψ), to rounding."""
    rates, law = _shape_rates(), lpsi_function()
    for _ in range(200):
        pf, pl = _random_pair(RNG)
        ul = np.array([RNG.uniform(-2, 2), RNG.uniform(-1, 1)])
        d, a1, a2 = RNG.uniform(0.05, 0.5), *RNG.uniform(0.2, 5, 2)
        l_d, psi_d = RNG.uniform(0.5, 3), RNG.uniform(-np.pi, np.pi)
        uf = np.asarray(law(pf, pl, ul, [l_d, psi_d], [d, a1, a2])).ravel()
        (length, bearing), (l_dot, psi_dot) = (
            np.asarray(a).ravel() for a in rates(pf, pl, uf, ul, d)
        )
        e_psi = np.arctan2(np.sin(psi_d - bearing), np.cos(psi_d - bearing))
        assert l_dot == pytest.approx(a1 * (l_d - length), abs=1e-9)
        assert psi_dot == pytest.approx(a2 * e_psi, abs=1e-9)


def test_ll_closed_loop_is_linear():
    """Under the l–l law, l̇i = αi (l_i^d − l_i) for both leaders, eq. (8)."""
    rates, law = _shape_rates(), ll_function()
    for _ in range(200):
        pf, p1 = _random_pair(RNG)
        _, p2 = _random_pair(RNG)
        u1, u2 = RNG.normal(size=2), RNG.normal(size=2)
        d, a1, a2 = RNG.uniform(0.05, 0.5), *RNG.uniform(0.2, 5, 2)
        l_d = RNG.uniform(0.5, 3, 2)
        uf, gap = law(pf, p1, u1, p2, u2, l_d, [d, a1, a2])
        if abs(float(gap)) < 1e-2:
            continue
        uf = np.asarray(uf).ravel()
        (l1, _), (l1_dot, _) = (np.asarray(a).ravel() for a in rates(pf, p1, uf, u1, d))
        (l2, _), (l2_dot, _) = (np.asarray(a).ravel() for a in rates(pf, p2, uf, u2, d))
        assert l1_dot == pytest.approx(a1 * (l_d[0] - l1), abs=1e-8)
        assert l2_dot == pytest.approx(a2 * (l_d[1] - l2), abs=1e-8)


def test_lpsi_equals_printed_eq3_where_defined():
    law = lpsi_function()
    checked = 0
    for _ in range(500):
        pf, pl = _random_pair(RNG)
        v1, w1 = RNG.uniform(-2, 2), RNG.uniform(-1, 1)
        d, a1, a2 = RNG.uniform(0.05, 0.5), *RNG.uniform(0.2, 5, 2)
        l_d, psi_d = RNG.uniform(0.5, 3), RNG.uniform(-np.pi, np.pi)
        if abs(np.cos(reference.shape(pf, pl, d)[2])) < 1e-3:
            continue
        ours = np.asarray(law(pf, pl, [v1, w1], [l_d, psi_d], [d, a1, a2])).ravel()
        paper = reference.lpsi_paper(pf, pl, v1, w1, l_d, psi_d, d, a1, a2)
        np.testing.assert_allclose(ours, paper, rtol=1e-9, atol=1e-9)
        checked += 1
    assert checked > 450


def test_lpsi_is_finite_where_the_printed_form_divides_by_zero():
    """At cos γ = 0 the printed eq. (3) has 0/0; the rotation form is finite and still
    linearises l and ψ."""
    law = lpsi_function()
    leader = np.array([0.0, 0.0, 0.0])
    d, psi = 0.2, 2.0
    c = np.array([np.cos(psi), np.sin(psi)])
    theta = psi - np.pi / 2  # γ = θ_L + ψ − θ_F = π/2
    follower = np.array([*(c - d * np.array([np.cos(theta), np.sin(theta)])), theta])
    u = np.asarray(law(follower, leader, [1.0, 0.2], [1.2, 2.1], [d, 2.0, 2.0])).ravel()
    assert np.all(np.isfinite(u))
    rates = _shape_rates()
    (_, _), (l_dot, psi_dot) = (
        np.asarray(a).ravel() for a in rates(follower, leader, u, [1.0, 0.2], d)
    )
    assert l_dot == pytest.approx(2.0 * 0.2, abs=1e-12)
    assert psi_dot == pytest.approx(2.0 * 0.1, abs=1e-12)


def test_ll_equals_printed_eq7_where_defined():
    law = ll_function()
    checked = 0
    for _ in range(500):
        pf, p1 = _random_pair(RNG)
        _, p2 = _random_pair(RNG)
        u1, u2 = RNG.normal(size=2), RNG.normal(size=2)
        d, a1, a2 = RNG.uniform(0.05, 0.5), *RNG.uniform(0.2, 5, 2)
        l_d = RNG.uniform(0.5, 3, 2)
        g1 = reference.shape(pf, p1, d)[2]
        g2 = reference.shape(pf, p2, d)[2]
        if abs(np.cos(g1)) < 1e-3 or abs(np.sin(g1 - g2)) < 1e-3:
            continue
        ours, gap = law(pf, p1, u1, p2, u2, l_d, [d, a1, a2])
        paper = reference.ll_paper(pf, p1, u1, p2, u2, l_d[0], l_d[1], d, a1, a2)
        np.testing.assert_allclose(np.asarray(ours).ravel(), paper, rtol=1e-8, atol=1e-8)
        assert float(gap) == pytest.approx(np.sin(g1 - g2), abs=1e-12)
        checked += 1
    assert checked > 400


def test_ll_reports_its_singular_configuration():
    """With the castor on the line through both leaders sin(γ1 − γ2) = 0: reported, and the
    control stays finite."""
    law = ll_function()
    d = 0.1
    p1, p2 = np.array([0.0, 0.0, 0.3]), np.array([2.0, 0.0, -0.2])
    castor_at = np.array([1.0, 0.0])
    follower = np.array([*(castor_at - d * np.array([np.cos(0.7), np.sin(0.7)])), 0.7])
    u, gap = law(follower, p1, [1, 0], p2, [1, 0], [1.2, 1.2], [d, 2, 2])
    assert abs(float(gap)) < 1e-12
    assert np.all(np.isfinite(np.asarray(u)))
    castor_at = np.array([1.0, 0.5])
    follower = np.array([*(castor_at - d * np.array([np.cos(0.7), np.sin(0.7)])), 0.7])
    _, gap = law(follower, p1, [1, 0], p2, [1, 0], [1.2, 1.2], [d, 2, 2])
    angle = np.arctan2(0.5, 1.0) - np.arctan2(0.5, -1.0)
    assert float(gap) == pytest.approx(np.sin(angle), abs=1e-12)


def test_obstacle_law_is_ll_on_a_still_leader_at_the_centre():
    """l–l on a leader and an obstacle holds the castor's distance to the obstacle surface."""
    pf, pl, ul = ca.SX.sym("pf", 3), ca.SX.sym("pl", 3), ca.SX.sym("ul", 2)
    obstacle, desired, params = ca.SX.sym("o", 6), ca.SX.sym("w", 2), ca.SX.sym("p", 3)
    u, _ = ll_obstacle_control(pf, pl, ul, obstacle, desired, params)
    law = ca.Function("f", [pf, pl, ul, obstacle, desired, params], [u])
    d = 0.1
    for _ in range(100):
        follower, leader = _random_pair(RNG)
        centre = RNG.uniform(-3, 3, 2)
        radius = RNG.uniform(0.1, 0.5)
        velocity = RNG.normal(size=2)
        want = RNG.uniform(0.3, 2, 2)
        disc = [*centre, radius, 0.0, 0.0, 0.0]
        uf = np.asarray(law(follower, leader, velocity, disc, want, [d, 2, 3]))
        uf = uf.ravel()
        c = follower[:2] + d * np.array([np.cos(follower[2]), np.sin(follower[2])])
        r = c - centre
        _, _, g = reference.shape(follower, [*centre, 0.0], d)
        _, _, g1 = reference.shape(follower, leader, d)
        if abs(np.sin(g1 - g)) < 1e-2:
            continue
        # d/dt |c − o| = r̂ · ċ with ċ = v e(θ) + d ω e⊥(θ)
        c_dot = uf[0] * np.array([np.cos(follower[2]), np.sin(follower[2])]) + d * uf[1] * np.array(
            [-np.sin(follower[2]), np.cos(follower[2])]
        )
        clearance = np.linalg.norm(r) - radius
        assert r @ c_dot / np.linalg.norm(r) == pytest.approx(3 * (want[1] - clearance), abs=1e-8)


def test_obstacle_law_holds_the_distance_to_a_wall():
    """A wall is the obstacle law's second leader too: its point nearest the castor, whose
    distance's gradient is the surface normal, so d/dt of the true distance to the rectangle
    (taken here by finite differences of ``Wall.distance``) is α2 (clearance_d − clearance)."""
    from formation.control.engine.layout import obstacle_row
    from formation.control.model.obstacles import Wall

    pf, pl, ul = ca.SX.sym("pf", 3), ca.SX.sym("pl", 3), ca.SX.sym("ul", 2)
    obstacle, desired, params = ca.SX.sym("o", 6), ca.SX.sym("w", 2), ca.SX.sym("p", 3)
    u, _ = ll_obstacle_control(pf, pl, ul, obstacle, desired, params)
    law = ca.Function("f", [pf, pl, ul, obstacle, desired, params], [u])
    d, checked = 0.1, 0
    for _ in range(200):
        follower, leader = _random_pair(RNG)
        wall = Wall(
            tuple(RNG.uniform(-3, 3, 2)), tuple(RNG.uniform(0.2, 2.0, 2)), RNG.uniform(-3, 3)
        )
        c = follower[:2] + d * np.array([np.cos(follower[2]), np.sin(follower[2])])
        clearance = float(wall.distance(c))
        if clearance < 0.05:
            continue
        want = RNG.uniform(0.3, 2, 2)
        uf = np.asarray(
            law(follower, leader, RNG.normal(size=2), obstacle_row(wall), want, [d, 2, 3])
        )
        uf = uf.ravel()
        heading = np.array([np.cos(follower[2]), np.sin(follower[2])])
        c_dot = uf[0] * heading + d * uf[1] * np.array([-heading[1], heading[0]])
        if np.abs(uf).max() > 1e3:  # near the singular configuration
            continue
        step = 1e-6
        rate = (float(wall.distance(c + step * c_dot)) - float(wall.distance(c - step * c_dot))) / (
            2 * step
        )
        assert rate == pytest.approx(3 * (want[1] - clearance), abs=1e-5)
        checked += 1
    assert checked > 100


def test_shape_bearing_is_wrapped():
    pf, pl, d = ca.SX.sym("pf", 3), ca.SX.sym("pl", 3), ca.SX.sym("d")
    f = ca.Function("s", [pf, pl, d], list(lpsi_shape(pf, pl, d)[:2]))
    for _ in range(100):
        follower, leader = _random_pair(RNG)
        leader[2] += RNG.integers(-5, 5) * 2 * np.pi
        _, psi = f(follower, leader, 0.1)
        assert -np.pi < float(psi) <= np.pi
        assert float(psi) == pytest.approx(reference.shape(follower, leader, 0.1)[1], abs=1e-12)


def test_ll_function_signature_is_the_embeddable_one():
    f = ll_function()
    assert f.n_in() == 7
    assert [f.size1_in(i) for i in range(7)] == [3, 3, 2, 3, 2, 2, 3]
    g = lpsi_function()
    assert [g.size1_in(i) for i in range(5)] == [3, 3, 2, 2, 3]
    assert g.size1_out(0) == 2

"""The trail law (control/laws/trail.py): its error dynamics against the closed form, its
linear turn-rate gain against (1 + s L/(N v))^(−N), string stability by the analysis and by
simulation, the C engine equal to the VM, and the corridor_file built-in."""

import math

import casadi as ca
import numpy as np
import pytest

from formation.control import (
    Follower,
    Formation,
    LoopSettings,
    LPsiLaw,
    Mode,
    SegmentMotion,
    Simulator,
    Switching,
    TrailLaw,
)
from formation.control.analysis.stability import frequency_response
from formation.control.analysis.string_stability import string_stability
from formation.control.laws.barrier import SafetyFilter
from formation.control.laws.lpsi import lpsi_control
from formation.control.laws.safety import Safety
from formation.control.laws.sensing import Sensing
from formation.control.laws.slots import TRAIL_LINKS
from formation.control.laws.trail import chain_length, frame_continuous
from formation.control.model.leader import DrivenMotion
from formation.control.model.obstacles import Wall
from formation.control.model.unicycle import unicycle_rhs
from formation.scenarios import load_scenario, loads_scenario, run
from formation.scenarios.spec.load import read_scenario_text

D = 0.2


def _file(law, robots, l=0.6, **limits):
    followers = tuple(Follower(f"R{i}", law(f"R{i - 1}", l, math.pi)) for i in range(2, robots + 1))
    return Formation("R1", followers, D, **limits)


def _start(robots, l=0.6):
    return [[0.0, 0.0, 0.0]] + [[-(l + D) * k, 0.0, 0.0] for k in range(1, robots)]


def _bend(radius, v=0.5):
    w = v / radius
    return SegmentMotion(((2.0, v, 0.0), (math.pi / 2 / w, v, w), (8.0, v, 0.0)))


def test_the_error_dynamics_are_l_psi_s_in_the_frame():
    """Along the closed loop of the continuous law, l and ψ measured from the frame's origin
    and heading obey l̇ = α1 (l_d − l) + l̇_d and ψ̇ = α2 (ψ_d − ψ) + ψ̇_d at any state: the
    identity of eq. (3), checked at random states, turning leaders and frames."""
    follower, leader = ca.SX.sym("f", 3), ca.SX.sym("L", 3)
    heard, links = ca.SX.sym("u", 2), ca.SX.sym("z", TRAIL_LINKS)
    desired, rate = ca.SX.sym("desired", 2), ca.SX.sym("rate", 2)
    gains = ca.DM([D, 1.3, 0.7])
    frame, link_rates = frame_continuous(links, leader, heard, chain_length(desired, D), D)
    u = lpsi_control(follower, leader, heard, desired, gains, rate, frame)
    castor = follower[:2] + D * ca.vertcat(ca.cos(follower[2]), ca.sin(follower[2]))
    r = castor - ca.vertcat(frame.x, frame.y)
    l = ca.norm_2(r)
    psi = ca.atan2(r[1], r[0]) - frame.heading
    state = ca.vertcat(follower, leader, links)
    flow = ca.vertcat(unicycle_rhs(follower, u), unicycle_rhs(leader, heard), link_rates)
    rates = ca.Function(
        "rates", [state, heard, desired, rate], [ca.jtimes(ca.vertcat(l, psi), state, flow), l, psi]
    )
    rng = np.random.default_rng(3)
    for _ in range(20):
        lead = rng.normal(0, 1, 3)
        chain = lead[2] + np.sort(rng.normal(0, 0.4, TRAIL_LINKS))
        me = np.array([lead[0] - 1.0, lead[1] + rng.normal(0, 0.5), lead[2] + rng.normal(0, 0.5)])
        want, want_rate = np.array([0.7, math.pi + rng.normal(0, 0.3)]), rng.normal(0, 0.2, 2)
        velocity = np.array([rng.uniform(0.2, 1.0), rng.normal(0, 0.6)])
        got, l_now, psi_now = (
            np.asarray(m).ravel()
            for m in rates(np.concatenate([me, lead, chain]), velocity, want, want_rate)
        )
        expected_psi = 0.7 * math.remainder(want[1] - psi_now[0], 2 * math.pi) + want_rate[1]
        assert got[0] == pytest.approx(1.3 * (want[0] - l_now[0]) + want_rate[0], abs=1e-9)
        assert got[1] == pytest.approx(expected_psi, abs=1e-9)


def test_a_straight_run_decays_as_exp_minus_alpha_t():
    """On a straight run the frame is the leader's, and the shape error (measured from the
    leader as for l–ψ) decays as exp(−α t) from where it starts."""
    formation = Formation("L", (Follower("F", TrailLaw("L", 0.8, math.pi), (1.5, 1.5)),), D)
    out = Simulator(formation).run(
        SegmentMotion.constant(0.5, 0.0, 4.0), [[0, 0, 0], [-1.3, 0.2, 0.1]], 0.01, 400
    )
    from formation.control.analysis.shape import shape_errors

    error = shape_errors(formation, out)[:, 0]
    t = out.t
    np.testing.assert_allclose(error[:, 0], error[0, 0] * np.exp(-1.5 * t), atol=1e-7)
    np.testing.assert_allclose(error[:, 1], error[0, 1] * np.exp(-1.5 * t), atol=1e-7)


@pytest.mark.parametrize("v", [0.3, 1.0])
def test_the_linear_gain_is_the_closed_form(v):
    """Per unit leader turn rate: l–ψ in file (v − l s)/(v + d s), the trail law
    (1 + s L/(N v))^(−N) with L = l + d, both measured at the analysis' frequencies."""
    for frequency in (0.01, 0.1, 0.5, 2.0):
        s = 2j * math.pi * frequency
        lpsi = frequency_response(_file(LPsiLaw, 2, 0.8), v, frequency).turn_gain[0]
        assert lpsi == pytest.approx(abs((v - 0.8 * s) / (v + D * s)), rel=1e-9)
        trail = frequency_response(_file(TrailLaw, 3, 0.8), v, frequency).turn_gain
        link = abs((1 + s * (0.8 + D) / (TRAIL_LINKS * v)) ** -TRAIL_LINKS)
        assert trail == pytest.approx([link, link**2], rel=1e-6)


def test_the_analysis_says_which_file_is_string_stable():
    lpsi = string_stability(_file(LPsiLaw, 4, 0.8), 0.5)
    assert lpsi.link_peak == pytest.approx([4.0] * 3, rel=1e-3)  # l/d, at high frequency
    assert not lpsi.stable.any() and lpsi.path_peak[-1] > 60
    trail = string_stability(_file(TrailLaw, 4, 0.8), 0.5)
    assert trail.stable.all() and (trail.link_peak <= 1 + 1e-9).all()
    assert trail.path_peak == pytest.approx([1.0] * 3, abs=1e-6)  # at low frequency
    assert (trail.link_frequency < 1e-3).all()


def _peak_ratios(control):
    peaks = np.abs(control[..., 1]).max(axis=0)
    return np.array([peaks[k] / peaks[:k].max() for k in range(1, len(peaks))]), peaks


@pytest.mark.parametrize("radius", [1.0, 20.0])
def test_no_robot_of_a_trail_file_turns_faster_than_those_ahead(radius):
    """Simulated at the robot's rate with its acceleration limits: a file of 8 through a bend
    of ``radius`` (κ L = 0.8 and 0.04). The wide bend keeps every peak within 5 % of the
    largest ahead (the 50 Hz tick's first-order overshoot, 2.5 %), the tight one within 10 %.
    The l–ψ file amplifies at every link."""
    limits = {"v_max": 1.5, "w_max": 3.0, "a_max": 2.0, "alpha_max": 8.0}
    settings = LoopSettings(rate=50.0)
    motion = DrivenMotion(_bend(radius), rate=50.0, a_max=2.0, alpha_max=8.0)
    steps = round((4.0 + math.pi / 2 * radius / 0.5 + 6.0) / 0.01)
    trail = Simulator(_file(TrailLaw, 8, **limits), settings).run(motion, _start(8), 0.01, steps)
    ratio, _ = _peak_ratios(trail.control)
    assert ratio.max() <= (1.1 if radius < 5 else 1.05)
    lpsi = Simulator(_file(LPsiLaw, 8, **limits), settings).run(motion, _start(8), 0.01, steps)
    lpsi_ratio, peaks = _peak_ratios(lpsi.control)
    assert lpsi_ratio[0] > 2.0 and peaks[1:].max() > 3 * peaks[0]


def test_the_c_engine_and_the_vm_agree_on_trail_followers_with_everything_on():
    """Switching at a wall, the stop hold and the singular guard, sensing noise, a rate and
    acceleration limits: the trail kernels give the same bits on both backends, and the
    followers switch."""
    formation = _file(TrailLaw, 4, v_max=1.5, w_max=3.0, a_max=2.0, alpha_max=8.0)
    wall = Wall((4.0, 0.55), (6.0, 0.2), 0.0)
    settings = LoopSettings(
        (wall,),
        Switching(distance=0.2),
        Safety(),
        Sensing(noise_l=0.005, noise_psi=0.005, delay=2),
        rate=50.0,
        # Off: on, it keeps the file off the wall before it switches (its own C-VM equality:
        # tests/test_barrier_engine.py).
        barrier=SafetyFilter(enabled=False),
    )
    motion = _bend(1.5)
    a = Simulator(formation, settings, backend="c").run(motion, _start(4), 0.01, 900)
    b = Simulator(formation, settings, backend="casadi").run(motion, _start(4), 0.01, 900)
    for name in ("pose", "control", "mode", "obstacle"):
        np.testing.assert_array_equal(getattr(a, name), getattr(b, name), err_msg=name)
    assert (a.mode[:, 1:] == Mode.TRAIL).any() and (a.mode == Mode.L_OBSTACLE).any()


def test_corridor_file_holds_twelve_robots_in_file_without_amplification():
    """The built-in: zero contacts, the echelon reached (error < 1e-2), no switch needed, and
    each robot's peak |ω| at most 1.1× the largest of the robots ahead of it."""
    result = run(load_scenario("corridor_file"))
    summary = result.summary
    assert len(result.scenario.formation.names) == 12
    assert summary.collisions == 0 and summary.final_shape_error < 1e-2
    assert summary.min_clearance.between_samples > 0.1
    assert summary.switches == [] or all(s.to != "l-obstacle" for s in summary.switches)
    peaks = np.array([summary.motion[n].max_abs_w for n in result.scenario.formation.names])
    ratio = [peaks[k] / peaks[:k].max() for k in range(1, len(peaks))]
    assert max(ratio) <= 1.1


@pytest.mark.xdist_group("corridor_bend")
def test_corridor_bend_in_file_on_the_trail_law_needs_no_wall_switch():
    """corridor_bend's transitions into single file, to the trail law instead of l–ψ (its plan
    shared with corridor_bend's tests): where l–ψ's R3 switches round the outer wall, the
    trail file keeps clear of both walls by itself, and transitions in and out work."""
    text, source = read_scenario_text("corridor_bend")
    into, back = text.index("# Into single file"), text.index("# Back to the triangle")
    text = text[:into] + text[into:back].replace('law = "l-psi"', 'law = "trail"') + text[back:]
    summary = run(loads_scenario(text, source)).summary
    assert summary.collisions == 0 and summary.final_shape_error < 1e-2
    assert not [s for s in summary.switches if s.to == "l-obstacle"]
    assert {s.robot for s in summary.switches if s.to == "trail"} == {"R2", "R3"}
    assert summary.min_clearance.robot_obstacle > 0.15

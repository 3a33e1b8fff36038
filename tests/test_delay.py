"""The delayed, sampled loop's analysis (control/analysis/delay.py) against simulations of the
loop as the engine runs it: command and shape-error amplitudes within 10 %, the delay margin
within a tick of a simulated recovery, and no delay the same as the sampled analysis."""

import math
import sys
from pathlib import Path

import numpy as np
import pytest

from formation.control import Follower, Formation, LLaw, LoopSettings, LPsiLaw, Simulator
from formation.control.analysis.delay import delay_margins, delayed_response
from formation.control.analysis.shape import shape_errors
from formation.control.analysis.stability import frequency_response, nominal
from formation.control.laws.sensing import Sensing
from formation.control.model.leader import DrivenMotion, OscillatingMotion

sys.path.insert(0, str(Path(__file__).resolve().parent.parent / "benchmarks"))
import delay_margin

TREE = Formation(
    "R1",
    (
        Follower("R2", LPsiLaw("R1", 1.0, 2.5)),
        Follower("R3", LPsiLaw("R1", 1.0, -2.5)),
        Follower("R4", LLaw(("R2", "R3"), (1.0, 1.0))),
        Follower("R5", LPsiLaw("R4", 0.8, math.pi)),
    ),
    0.2,
)


def test_no_delay_is_the_sampled_analysis():
    """Solved robot by robot (control/analysis/response.py) and, given the poses to linearise
    about, as one solve of the whole sampled or continuous loop: the same response."""
    for frequency in (0.1, 0.4):
        a = delayed_response(TREE, 0.5, frequency, period=0.05, delay=0)
        b = frequency_response(TREE, 0.5, frequency, nominal(TREE), rate=20.0)
        np.testing.assert_allclose(a.turn_gain, b.turn_gain, rtol=1e-9)
        np.testing.assert_allclose(a.shape_gain, b.shape_gain, rtol=1e-9, atol=1e-14)
        c = frequency_response(TREE, 0.5, frequency)
        d = frequency_response(TREE, 0.5, frequency, nominal(TREE))
        np.testing.assert_allclose(c.turn_gain, d.turn_gain, rtol=1e-9)
        np.testing.assert_allclose(c.speed_gain, d.speed_gain, rtol=1e-9, atol=1e-14)


def _amplitudes(out, formation, seconds):
    """Half the peak-to-peak of each follower's ω and of its shape errors over the last
    ``seconds`` of a run."""
    tail = out.t >= out.t[-1] - seconds
    w = out.control[tail, 1:, 1]
    error = shape_errors(formation, out)[tail]
    return (w.max(axis=0) - w.min(axis=0)) / 2, (error.max(axis=0) - error.min(axis=0)) / 2


@pytest.mark.parametrize(("ticks", "delay"), [(5, 1), (5, 3), (2, 6), (1, 12)])
def test_the_delayed_loop_is_predicted_within_ten_percent(ticks, delay):
    """``delay`` ticks of ``ticks`` steps (the engine counts a delay in ticks at a rate)."""
    amplitude, frequency, dt = 0.02, 0.25, 0.01
    rate = 1 / (ticks * dt)
    motion = DrivenMotion(OscillatingMotion(0.5, amplitude, frequency), rate=rate)
    settings = LoopSettings(sensing=Sensing(delay=delay), rate=rate if ticks > 1 else None)
    out = Simulator(TREE, settings).run(motion, nominal(TREE), dt, 4000)
    turn, shape = _amplitudes(out, TREE, 8.0)
    predicted = delayed_response(TREE, 0.5, frequency, period=ticks * dt, delay=delay)
    np.testing.assert_allclose(turn, amplitude * predicted.turn_gain, rtol=0.1)
    # The distance error of a follower straight behind its leader is quadratic in the
    # disturbance (zero in the linearisation): compared where the prediction is first order.
    expected = amplitude * predicted.shape_gain
    first_order = expected > 0.1 * expected.max()
    np.testing.assert_allclose(shape[first_order], expected[first_order], rtol=0.1)
    assert (shape[~first_order] < 0.25 * expected.max()).all()
    # The delay excites shape errors the exact loop does not have.
    assert shape.max() > 1e-4


@pytest.mark.parametrize(
    "change", [{}, {"d": 0.4, "alpha1": 1.0, "alpha2": 1.0, "l": 2.0}], ids=["base", "slow"]
)
def test_the_delay_margin_is_the_simulated_one(change):
    """As benchmarks/delay_margin.py measures it (its own recovery test, imported): recovery
    from a 0.05 rad heading error."""
    case = {**delay_margin.BASE, **change}
    margin = delay_margins(delay_margin.formation_of(case), case["v_leader"], period=0.01)[0]
    steps = round(margin / 0.01)
    assert 0 < steps < 200
    assert delay_margin.recovers(case, steps - 1) and not delay_margin.recovers(case, steps + 2)


@pytest.mark.parametrize(("delay", "unstable"), [(3, False), (12, True)])
def test_analyze_says_when_the_delay_is_beyond_a_margin(delay, unstable):
    from formation.scenarios import loads_scenario
    from formation.scenarios.jobs.analyze import analysis_table, analyze_scenario
    from formation.scenarios.spec.load import read_scenario_text

    text, source = read_scenario_text("lines_and_arcs")
    delayed = text.replace("[robot]", f"[sensing]\ndelay = {delay}\n\n[robot]")
    scenario = loads_scenario(delayed, source)
    analysis = analyze_scenario(scenario, 0.1, 0.2)
    table = analysis_table(analysis)
    assert analysis.delay == delay and f"measuring {delay} tick(s) late" in table
    assert ("UNSTABLE" in table) is unstable
    if unstable:  # the simulated safe amplitude agrees: hardly any disturbance is safe
        assert analysis.onset.safe < 0.01

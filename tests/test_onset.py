"""The safe leader amplitude (control/analysis/onset.py) against an independent, longer and finer
search on formations, frequencies, loops and phases it was not tuned to: never above the
simulated onset, and at least 0.75 of it, where the linear prediction errs on the unsafe side;
and it holds whatever the disturbance's phase at the start."""

import math

import numpy as np
import pytest

from formation.control import Follower, Formation, LLaw, LoopSettings, LPsiLaw, Simulator, TrailLaw
from formation.control.analysis.onset import PHASES, FromStraight, saturation_onset
from formation.control.analysis.stability import nominal
from formation.control.model.leader import DrivenMotion, OscillatingMotion
from formation.scenarios.report.findings import saturated_time

LIMITS = {"v_max": 1.5, "w_max": 3.0, "v_min": -0.1, "a_max": 2.0, "alpha_max": 8.0}


def _chain(law=LPsiLaw, robots=5):
    return Formation(
        "R1",
        tuple(Follower(f"R{i}", law(f"R{i - 1}", 0.6, math.pi)) for i in range(2, robots + 1)),
        0.2,
        **LIMITS,
    )


def _star():
    followers = []
    for i in range(1, 7):
        rank, side = (i + 1) // 2, 1 if i % 2 else -1
        followers.append(Follower(f"R{i + 1}", LPsiLaw("R1", 0.9 * rank, side * 2.4)))
    return Formation("R1", tuple(followers), 0.2, **LIMITS)


def _tree():
    return Formation(
        "R1",
        (
            Follower("R2", LPsiLaw("R1", 1.0, 2.4)),
            Follower("R3", LPsiLaw("R1", 1.0, -2.4)),
            Follower("R4", LLaw(("R2", "R3"), (1.0, 1.0))),
            Follower("R5", LPsiLaw("R4", 0.8, math.pi)),
            Follower("R6", LPsiLaw("R2", 0.8, 2.6)),
        ),
        0.2,
        **LIMITS,
    )


OFF_GRID = (0.3 * math.pi, 0.45 * math.pi, 0.55 * math.pi, 1.45 * math.pi)
"""rad: phases near a cosine start (where the onset is lowest), none of the analysis' own."""


def _saturates(formation, settings, amplitude, frequency, phase, v=0.5, steps=6000):
    """Saturation as the run's report measures it (findings.saturated_time), the leader's
    disturbance begun from the straight run."""
    motion = DrivenMotion(
        FromStraight(OscillatingMotion(v, amplitude, frequency, phase)),
        rate=settings.rate,
        a_max=formation.a_max,
        alpha_max=formation.alpha_max,
    )
    out = Simulator(formation, settings).run(motion, nominal(formation), 0.01, steps)
    seconds = saturated_time(out, formation.v_max, formation.w_max, formation.v_min)
    return max(s for name, s in seconds.items() if name != formation.leader) > 0


def _onset(formation, settings, frequency, v=0.5):
    """The simulated onset, searched apart: 60 s runs, 0.5 % apart, the least over
    :data:`OFF_GRID` phases."""

    def saturates(amplitude):
        return any(_saturates(formation, settings, amplitude, frequency, p, v) for p in OFF_GRID)

    low, high = 0.0, formation.w_max
    if not saturates(high):
        return math.inf
    while high - low > 0.005 * high:
        middle = (low + high) / 2
        low, high = (low, middle) if saturates(middle) else (middle, high)
    return high


CASES = [
    ("chain", _chain(), LoopSettings(rate=50.0), 0.15),
    ("chain", _chain(), LoopSettings(), 0.35),
    ("star", _star(), LoopSettings(rate=50.0), 0.35),
    ("tree", _tree(), LoopSettings(rate=20.0), 0.15),
    ("trail", _chain(TrailLaw), LoopSettings(rate=50.0), 0.35),
]


@pytest.mark.parametrize(("name", "formation", "settings", "frequency"), CASES)
def test_the_safe_amplitude_errs_on_the_safe_side_by_little(name, formation, settings, frequency):
    found = saturation_onset(formation, 0.5, frequency, settings=settings)
    onset = _onset(formation, settings, frequency)
    assert found.safe <= onset
    assert found.safe >= 0.75 * onset
    assert found.saturating >= found.safe
    if name == "tree":
        gaps = found.min_sin_gap
        assert np.isfinite(gaps[2]) and 0 < gaps[2] <= 1 and np.isnan(gaps[[0, 1, 3, 4]]).all()


def test_the_linear_prediction_alone_errs_on_the_unsafe_side():
    """Why the simulation: on the star the first harmonic promises more than the robots do."""
    found = saturation_onset(_star(), 0.5, 0.35, settings=LoopSettings(rate=50.0))
    assert found.linear > found.saturating


def test_a_very_slow_disturbance_is_its_peak_held_and_finishes():
    """At 1e-4 Hz five periods are 14 hours of rollout: the run is capped and the leader holds
    ±A instead, the quasi-static worst case, so the safe amplitude is still below the onset
    of a steady turn and a slow disturbance is no more lenient than a faster one."""
    settings = LoopSettings(rate=50.0)
    slow = saturation_onset(_chain(), 0.5, 1e-4, settings=settings)
    faster = saturation_onset(_chain(), 0.5, 0.05, settings=settings)
    assert 0 < slow.safe <= slow.saturating <= faster.saturating * 1.05


@pytest.mark.parametrize(("name", "formation", "settings", "frequency"), CASES[:4])
def test_the_safe_amplitude_holds_from_any_phase(name, formation, settings, frequency):
    """It held only for a sine starting at zero: the same amplitude as a cosine saturated the
    followers. 24 phases between the analysis' own, each run at the safe amplitude: none
    saturates; and half as much again saturates from a cosine start: the amplitude is sharp."""
    found = saturation_onset(formation, 0.5, frequency, settings=settings)
    between = [(k + 0.5) * 2 * math.pi / 24 for k in range(24)]
    assert not any(_saturates(formation, settings, found.safe, frequency, p) for p in between)
    assert len(PHASES) >= 8
    assert _saturates(formation, settings, 1.5 * found.safe, frequency, math.pi / 2)

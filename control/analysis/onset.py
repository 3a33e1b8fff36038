"""The leader disturbance at which a formation's commands first reach a limit, found by
simulating the loop as it runs: the safe-side check of the linear prediction.

The linear prediction (:func:`~formation.control.analysis.stability.frequency_response`) is
the amplitude at which the first-harmonic response of the commands meets a limit. It misses
the large-signal effects: a follower on a long arm turns its leader's turn into a mean change
of speed (``l A / v`` is not small), its turn rate gains harmonics, and the lower speed limit
``v_min``, the acceleration limits and the control tick clip what the linear loop passes. On
the formations of ``tests/test_onset.py`` it was mostly above the simulated onset, the unsafe
side. So the safe amplitude is measured instead: the leader, driven at the robot's rate within
its acceleration limits from the straight run, turns as ``A sin(2π f t + φ)`` for a while,
from each of the :data:`PHASES` (a cosine start, turning at full rate as soon as the leader
can, saturates from 0.3–0.6 of the amplitude a sine start takes on the formations of
``tests/test_onset.py``), and a bisection on ``A`` finds the largest amplitude
at which no follower's command reaches ``v_max``, ``w_max`` or ``v_min`` from any of them,
reported one bisection step below what was seen clean."""

import math
from dataclasses import dataclass

import numpy as np
from numpy.typing import NDArray

from formation.control.analysis.stability import frequency_response, nominal
from formation.control.engine.settings import LoopSettings
from formation.control.engine.simulator import Simulator
from formation.control.model.formation import Formation, LLaw
from formation.control.model.leader import (
    DrivenMotion,
    LeaderMotion,
    OscillatingMotion,
    SegmentMotion,
)

RESOLUTION = 0.02
"""The bisection stops when the clean and the saturating amplitudes are this close (ratio)."""


@dataclass(frozen=True)
class Onset:
    """The safe leader amplitude (rad/s, at ``frequency`` Hz and ``v`` m/s): the largest
    simulated clean from every one of the :data:`PHASES`, one :data:`RESOLUTION` step
    lowered; the smallest simulated saturating from any (inf: none up to the leader's own
    ``w_max``); the linear prediction; and per follower (formation order) the smallest
    ``|sin(γ1 − γ2)|`` of an l–l follower at the safe amplitude (NaN for the other laws)."""

    safe: float
    saturating: float
    linear: float
    min_sin_gap: NDArray[np.float64]
    frequency: float
    v: float


PHASES = tuple(k * math.pi / 8 for k in range(16))
"""rad: the disturbance's phases at the start simulated (the safe amplitude holds for all)."""

LONGEST = 120.0
"""s: the longest run. Slower disturbances are quasi-static: the leader holds ``±A`` instead."""


def _run(
    formation: Formation,
    settings: LoopSettings,
    v: float,
    amplitude: float,
    frequency: float,
    dt: float,
    steps: int,
) -> tuple[bool, NDArray[np.float64]]:
    if 5.0 / frequency <= LONGEST:
        motions: list[LeaderMotion] = [
            OscillatingMotion(v, amplitude, frequency, p) for p in PHASES
        ]
    else:  # a turn that slow is its peak held: both ways round
        half = steps * dt / 2
        turns = ((half, v, amplitude), (half, v, -amplitude))
        motions = [SegmentMotion(turns), SegmentMotion(turns[::-1])]
    seen = []
    for motion in motions:
        hit, gaps = _saturates(formation, settings, motion, dt, steps)
        if hit:  # the amplitude is not safe: the other phases need not be run
            return True, gaps
        seen.append(gaps)
    return False, np.min(seen, axis=0)


@dataclass(frozen=True)
class FromStraight:
    """``motion`` begun from the straight run the formation starts in: its first command
    without a turn, so the leader's driver turns into it within ``alpha_max`` (a disturbance
    starting at its peak is no step of the leader's turn rate)."""

    motion: LeaderMotion

    def stage_controls(self, dt: float, steps: int) -> NDArray[np.float64]:
        controls = np.array(self.motion.stage_controls(dt, steps), dtype=float)
        controls[0, :, 1] = 0.0
        return controls


def _saturates(
    formation: Formation, settings: LoopSettings, given: "LeaderMotion", dt: float, steps: int
) -> tuple[bool, NDArray[np.float64]]:
    motion = DrivenMotion(
        FromStraight(given),
        rate=settings.rate,
        a_max=formation.a_max,
        alpha_max=formation.alpha_max,
    )
    out = Simulator(formation, settings).run(motion, nominal(formation), dt, steps)
    command = out.control[:-1, 1:]
    hit = ~np.isfinite(command).all(axis=-1)
    if formation.w_max is not None:
        hit |= np.abs(command[..., 1]) >= formation.w_max * (1 - 1e-9)
    if formation.v_max is not None:
        hit |= np.abs(command[..., 0]) >= formation.v_max * (1 - 1e-9)
        v_min = -formation.v_max if formation.v_min is None else formation.v_min
        hit |= command[..., 0] <= v_min * (1 - 1e-9) if v_min < 0 else command[..., 0] <= v_min
    gaps = np.abs(out.sin_gap[:, 1:])
    seen = np.where(np.isfinite(gaps), gaps, np.inf).min(axis=0)
    return bool(hit.any()), seen


def saturation_onset(
    formation: Formation,
    v: float,
    frequency: float,
    *,
    settings: LoopSettings = LoopSettings(),
    dt: float = 0.01,
    seconds: float | None = None,
) -> Onset:
    """The safe amplitude of ``formation`` driving at ``v`` with its leader's turn rate
    disturbed at ``frequency`` (see the module's docstring), simulated for ``seconds`` (by
    default five periods, at least 20 s and at most :data:`LONGEST`; slower, the peak turn
    held each way) in ``settings``."""
    if not (v > 0 and frequency > 0 and dt > 0):
        raise ValueError("v, frequency and dt must be positive")
    duration = min(max(20.0, 5.0 / frequency), LONGEST) if seconds is None else seconds
    steps = max(1, round(duration / dt))
    linear = float(frequency_response(formation, v, frequency).saturating_amplitude.min())
    cap = formation.w_max if formation.w_max is not None else 10.0
    clean, saturating = 0.0, math.inf
    gaps = np.full(len(formation.followers), math.inf)
    trial = min(linear, cap) if math.isfinite(linear) else cap
    while math.isinf(saturating) and trial <= cap:
        hit, seen = _run(formation, settings, v, trial, frequency, dt, steps)
        if hit:
            saturating = trial
        else:
            clean, gaps = trial, seen
            if trial == cap:
                break
            trial = min(2 * trial, cap)
    while math.isfinite(saturating) and saturating > max(clean * (1 + RESOLUTION), 1e-6 * cap):
        middle = saturating / 2 if clean == 0 else math.sqrt(clean * saturating)
        hit, seen = _run(formation, settings, v, middle, frequency, dt, steps)
        if hit:
            saturating = middle
        else:
            clean, gaps = middle, seen
    two = np.array([isinstance(f.law, LLaw) for f in formation.followers])
    return Onset(
        safe=clean / (1 + RESOLUTION),
        saturating=saturating,
        linear=linear,
        min_sin_gap=np.where(two, gaps, np.nan),
        frequency=frequency,
        v=v,
    )

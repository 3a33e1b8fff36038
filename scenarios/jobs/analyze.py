"""``formation analyze``: a scenario's leader-to-formation response, as a table, JSON and a
figure (see :mod:`formation.control.analysis.stability` for the derivation)."""

from dataclasses import dataclass
from pathlib import Path

import numpy as np
from matplotlib.figure import Figure
from matplotlib.ticker import MaxNLocator
from numpy.typing import NDArray

from formation.control.analysis.delay import delay_margins, delayed_response
from formation.control.analysis.onset import Onset, saturation_onset
from formation.control.analysis.response import Loop
from formation.control.analysis.stability import Response, frequency_response
from formation.control.analysis.string_stability import StringStability, string_stability
from formation.control.engine.settings import LoopSettings
from formation.control.laws.sensing import Sensing
from formation.control.model.formation import TrailLaw
from formation.scenarios.spec.errors import ScenarioError
from formation.scenarios.spec.scenario import Scenario

DEFAULT_AMPLITUDE = 0.1
"""rad/s: the leader's turn-rate disturbance analysed unless ``--disturbance`` says."""
DEFAULT_FREQUENCY = 0.2
"""Hz."""


@dataclass(frozen=True)
class Analysis:
    """The response and, per follower, the predicted amplitudes of its turn rate (rad/s) and
    speed (m/s) under the leader's ``amplitude`` (rad/s) disturbance, and whether its commands
    then reach their limits (by the linear prediction); the safe amplitude found by
    simulating the loop as it runs (:mod:`formation.control.analysis.onset`); the string
    stability of every link and path; each follower's delay margin (s); whether the loop was
    analysed in continuous time although the robot has a rate; and the measurements' delay
    (ticks). The sampled and delayed analyses do not take trail followers' frames yet: with
    one, the margins are None and the loop is analysed in continuous time."""

    scenario: str
    amplitude: float
    response: Response
    turn: list[float]
    speed: list[float]
    saturates: list[bool]
    string: StringStability
    onset: Onset
    delay_margin: NDArray[np.float64] | None = None
    continuous_only: bool = False
    delay: int = 0

    def to_dict(self) -> dict[str, object]:
        """The analysis as ``analysis.json`` writes it: each quantity's key ends in its unit
        (``_ratio``: of like units; docs/stability.md lists them)."""
        r, string = self.response, self.string
        return {
            "scenario": self.scenario,
            "v_m_s": r.v,
            "amplitude_rad_s": self.amplitude,
            "frequency_hz": r.frequency,
            "rate_hz": r.rate,
            "delay_ticks": self.delay,
            "peak_search_hz": [float(string.frequencies[0]), float(string.frequencies[-1])],
            "string_stable": bool(string.stable.all()),
            "safe_amplitude_rad_s": self.onset.safe,
            "simulated_saturating_amplitude_rad_s": _finite(self.onset.saturating),
            "linear_safe_amplitude_rad_s": _finite(self.onset.linear),
            "followers": [
                {
                    "name": name,
                    "depth": int(r.depth[j]),
                    "turn_gain_ratio": float(r.turn_gain[j]),
                    "speed_gain_m_s_per_rad_s": float(r.speed_gain[j]),
                    "shape_gain_m_or_rad_per_rad_s": float(r.shape_gain[j].max()),
                    "turn_amplitude_rad_s": self.turn[j],
                    "speed_amplitude_m_s": self.speed[j],
                    "saturating_amplitude_rad_s": _finite(float(r.saturating_amplitude[j])),
                    "saturates": self.saturates[j],
                    "link_peak_ratio": float(string.link_peak[j]),
                    "link_peak_frequency_hz": float(string.link_frequency[j]),
                    "path_peak_ratio": float(string.path_peak[j]),
                    "path_peak_frequency_hz": float(string.path_frequency[j]),
                    "string_stable": bool(string.stable[j]),
                    "min_sin_gap": _finite(float(self.onset.min_sin_gap[j])),
                    "delay_margin_s": None
                    if self.delay_margin is None
                    else float(self.delay_margin[j]),
                }
                for j, name in enumerate(r.names)
            ],
        }


def _finite(value: float) -> float | None:
    return value if np.isfinite(value) else None


def nominal_speed(scenario: Scenario) -> float:
    """The lead robot's mean speed: its segments' or its plan's straight-line distance."""
    if scenario.motion is not None:
        table = np.asarray(scenario.motion.segments, dtype=float).reshape(-1, 3)
        speed = float((table[:, 0] * table[:, 1]).sum() / table[:, 0].sum())
    else:
        assert scenario.planning is not None
        start, goal = scenario.planning.start, scenario.planning.goal
        speed = float(np.hypot(goal[0] - start[0], goal[1] - start[1]) / scenario.duration)
    if not speed > 0:
        raise ScenarioError(
            scenario.source, "leader", "the analysis needs a leader driving forwards"
        )
    return speed


STRING_FREQUENCIES = (1e-3, 10**1.5, 120)
"""Hz: from, to and how many (log-spaced) where ``formation analyze`` looks for each link's
peak gain; a sampled loop's only up to its Nyquist frequency."""


def string_grid(loop: Loop, frequency: float) -> NDArray[np.float64]:
    """The frequencies (Hz) of the string-stability peaks: :data:`STRING_FREQUENCIES`, cut at
    the ``loop``'s Nyquist frequency, with the disturbance's ``frequency``, so that each
    peak bounds the gain reported at it."""
    low, high, count = STRING_FREQUENCIES
    top = high if loop.nyquist is None else min(high, loop.nyquist)
    grid = np.logspace(np.log10(low), np.log10(top), count)
    grid[-1] = top  # not above it by rounding
    return np.union1d(grid, [frequency])


def analysis_loop(scenario: Scenario, trails: bool) -> Loop:
    """The loop analysed: sampled at the robot's rate (every step with a sensing delay but no
    rate), its measurements ``[sensing] delay`` ticks late; continuous without a rate or a
    delay, and with trail followers (not in the sampled analysis yet)."""
    rate = scenario.robot.rate
    delay = 0 if scenario.sensing is None else scenario.sensing.delay
    if trails or (rate is None and not delay):
        return Loop()
    return Loop(scenario.dt if rate is None else 1.0 / rate, delay)


def analyze_scenario(scenario: Scenario, amplitude: float, frequency: float) -> Analysis:
    formation = scenario.formation
    trails = any(isinstance(f.law, TrailLaw) for f in formation.followers)
    rate = scenario.robot.rate
    v = nominal_speed(scenario)
    period = scenario.dt if rate is None else 1.0 / rate
    delay = 0 if scenario.sensing is None else scenario.sensing.delay
    loop = analysis_loop(scenario, trails)
    if loop.nyquist is not None and frequency > loop.nyquist * (1 + 1e-12):
        raise ScenarioError(
            "--disturbance",
            "",
            f"{frequency:g} Hz is above the Nyquist frequency, {loop.nyquist:g} Hz, of the "
            f"loop sampled at {1 / period:g} Hz",
        )
    margins = None
    try:
        if loop.period is None:
            response = frequency_response(formation, v, frequency)
        else:
            response = delayed_response(
                formation, v, frequency, period=loop.period, delay=loop.delay
            )
        with np.errstate(over="ignore", invalid="ignore"):
            string = string_stability(formation, v, string_grid(loop, frequency), loop=loop)
        _check_finite(scenario, response, string, frequency)
        if not trails:
            margins = delay_margins(formation, v, period=period)
        delayed = Sensing(delay=delay) if delay else None
        onset = saturation_onset(
            formation, v, frequency, settings=LoopSettings(sensing=delayed, rate=rate)
        )
    except ValueError as e:
        raise ScenarioError(scenario.source, "followers", str(e)) from None
    turn = [float(amplitude * g) for g in response.turn_gain]
    speed = [float(amplitude * g) for g in response.speed_gain]
    saturates = [bool(amplitude >= a) for a in response.saturating_amplitude]
    continuous_only = trails and rate is not None
    return Analysis(
        scenario.name,
        amplitude,
        response,
        turn,
        speed,
        saturates,
        string,
        onset,
        margins,
        continuous_only,
        loop.delay,
    )


def _check_finite(
    scenario: Scenario, response: Response, string: StringStability, frequency: float
) -> None:
    """A gain beyond floating point (a deep chain amplifying at every link) or a singular
    response is refused, naming the first follower where it is."""
    gains = np.column_stack(
        [response.turn_gain, response.speed_gain, response.shape_gain, string.path_peak]
    )
    bad = ~np.isfinite(gains).all(axis=1)
    if not bad.any():
        return
    j = int(np.argmax(bad))
    name, depth = response.names[j], int(response.depth[j])
    seen = gains[np.isfinite(gains)]
    if np.isinf(gains[j]).any() or (seen.size and seen.max() > 1e300):  # nan past an overflow
        why = "the linear gains overflow (above 1e308): the formation amplifies its leader's turn"
    else:
        why = f"the response at {frequency:g} Hz is singular"
    raise ScenarioError(scenario.source, "followers", f"{why}, from {name} (depth {depth}) on")


def analysis_table(analysis: Analysis) -> str:
    """The analysis as the lines ``formation analyze`` prints."""
    r = analysis.response
    lines = [
        f"{analysis.scenario}: leader ω disturbed by {analysis.amplitude:g} rad/s at "
        f"{r.frequency:g} Hz, driving at {r.v:.3g} m/s"
        + ("" if r.rate is None else f", the loop sampled at {r.rate:g} Hz")
        + (f", measuring {analysis.delay} tick(s) late" if analysis.delay else "")
        + (
            ", in continuous time (the sampled analysis takes no trail followers yet)"
            if analysis.continuous_only
            else ""
        ),
        f"{'robot':>8} {'depth':>5} {'ω gain':>8} {'ω ampl.':>9} {'v ampl.':>9} "
        f"{'saturates at':>13} {'link peak':>10} {'at':>9} {'path peak':>10}",
    ]
    string = analysis.string
    for j, name in enumerate(r.names):
        limit = r.saturating_amplitude[j]
        at = "never" if not np.isfinite(limit) else f"{limit:.3g} rad/s"
        flag = "  <- saturates" if analysis.saturates[j] else ""
        lines.append(
            f"{name:>8} {int(r.depth[j]):>5} {r.turn_gain[j]:>8.3f} {analysis.turn[j]:>7.3f}   "
            f"{analysis.speed[j]:>7.3f}   {at:>13} {string.link_peak[j]:>10.3f} "
            f"{string.link_frequency[j]:>6.3g} Hz {string.path_peak[j]:>10.3g}{flag}"
        )
    unstable = [n for n, ok in zip(r.names, string.stable, strict=True) if not ok]
    if unstable:
        lines.append(
            f"string stability: no, the links to {', '.join(unstable)} amplify their leaders' "
            f"turn rate (peak gain above 1 over {_band(string)})"
        )
    else:
        lines.append(
            f"string stability: yes, no link's peak turn-rate gain is above 1 over {_band(string)}"
        )
    onset = analysis.onset
    verdict = "within it" if analysis.amplitude <= onset.safe else "ABOVE it: expect saturation"
    safe = (
        f"{onset.safe:.3g}"
        if onset.safe > 0
        else f"none, saturating down to {onset.saturating:.3g}"
    )
    lines.append(
        f"safe leader amplitude: {safe} rad/s from any phase, simulated at the "
        f"robot's rate and limits (the linear prediction says {onset.linear:.3g}); "
        f"{analysis.amplitude:g} rad/s is {verdict}"
    )
    if analysis.delay_margin is not None:
        margins = ", ".join(
            f"{n} {m:.3g} s" for n, m in zip(r.names, analysis.delay_margin, strict=True)
        )
        lines.append(f"delay margins (sensing delay each follower's loop takes): {margins}")
        late = analysis.delay / r.rate if r.rate else 0.0
        beyond = [n for n, m in zip(r.names, analysis.delay_margin, strict=True) if late > m]
        if beyond:
            lines.append(
                f"UNSTABLE: the measurements' {late:.3g} s delay is beyond the margin of "
                f"{', '.join(beyond)}; the amplitudes above do not hold"
            )
    for j, gap in enumerate(onset.min_sin_gap):
        if np.isfinite(gap):
            near = "  <- near its singular configuration" if gap < 0.2 else ""
            lines.append(f"{r.names[j]}: smallest |sin(γ1 − γ2)| there {gap:.3f}{near}")
    shape = analysis.amplitude * float(r.shape_gain.max(initial=0.0))
    if r.rate is None:
        lines.append("shape errors: not excited (the laws feed the leaders' velocities forward)")
    else:
        lines.append(
            f"shape errors: up to {shape:.3g} (m or rad), from the commands held between "
            f"ticks at {r.rate:g} Hz"
            + (" and the measurements' delay" if analysis.delay else "")
            + " (none in continuous time)"
        )
    return "\n".join(lines)


def _band(string: StringStability) -> str:
    """Where the peaks were sought, and in which loop."""
    grid, loop = string.frequencies, string.loop
    band = f"{grid[0]:.3g}–{grid[-1]:.3g} Hz"
    if loop.period is None:
        return f"{band}, the continuous-time loop"
    return f"{band}, up to the Nyquist frequency of the loop sampled at {1 / loop.period:g} Hz"


def analysis_figure(analysis: Analysis, path: Path, w_max: float | None) -> None:
    """Turn-rate amplitude against graph depth, each follower a dot, the limit a line."""
    r = analysis.response
    fig = Figure(figsize=(6.5, 4.0), layout="constrained")
    ax = fig.subplots()
    ax.scatter(r.depth, analysis.turn, color="#1f77b4", zorder=3)
    for j, name in enumerate(r.names):
        ax.annotate(
            name,
            (r.depth[j], analysis.turn[j]),
            fontsize=7,
            xytext=(4, 2),
            textcoords="offset points",
        )
    if w_max is not None:
        ax.axhline(w_max, color="#d62728", lw=1.0, ls="--", label=f"w_max = {w_max:g} rad/s")
    ax.axhline(
        analysis.amplitude,
        color="0.5",
        lw=0.8,
        ls=":",
        label=f"the leader's disturbance, {analysis.amplitude:g} rad/s",
    )
    ax.set_yscale("log")
    top = max([float(np.max(analysis.turn)), analysis.amplitude, w_max or 0.0])
    ax.set_ylim(top=top * 8.0)  # the limit line inside the axes, the legend above it
    ax.legend(fontsize=8, loc="upper left")
    ax.xaxis.set_major_locator(MaxNLocator(integer=True))
    ax.set_xlabel("depth in the formation graph")
    ax.set_ylabel("predicted turn-rate amplitude [rad/s]")
    ax.set_title(
        f"{analysis.scenario}: leader ω disturbed by {analysis.amplitude:g} rad/s at "
        f"{r.frequency:g} Hz, v = {r.v:.2g} m/s",
        fontsize=9,
    )
    ax.grid(True, which="both", alpha=0.3)
    fig.savefig(path, dpi=110)

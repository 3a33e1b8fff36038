"""The leader-to-formation analysis (``formation analyze``) against simulation: its linearised
gains predict the followers' turn rates, leader disturbances leave the shape errors alone, and
it tells a chained V, which saturates, from a star V, which does not."""

import json
import warnings
from dataclasses import replace
from pathlib import Path

import numpy as np
import pytest
from fixtures import builtin_text

from formation.control import Follower, Formation, LLaw, LoopSettings, LPsiLaw, Simulator
from formation.control.analysis.shape import shape_errors
from formation.control.analysis.stability import frequency_response, nominal
from formation.control.analysis.string_stability import string_stability
from formation.control.model.leader import DrivenMotion, OscillatingMotion
from formation.scenarios import load_scenario
from formation.scenarios.cli import main
from formation.scenarios.jobs.analyze import analysis_table, analyze_scenario
from formation.scenarios.jobs.compare import v_formation
from formation.scenarios.report.findings import saturated_time
from formation.scenarios.spec.errors import ScenarioError

CHAIN = Formation(
    "R0",
    tuple(Follower(f"R{i}", LPsiLaw(f"R{i - 1}", 0.5, np.pi)) for i in range(1, 9)),
    0.3,
    v_max=1.5,
    w_max=3.0,
)


def _steady_peaks(formation, amplitude, frequency):
    motion = OscillatingMotion(0.5, amplitude, frequency)
    trajectory = Simulator(formation).run(motion, nominal(formation), 0.01, 6000)
    steady = trajectory.t > 30.0
    return trajectory, np.abs(trajectory.control[steady, 1:, 1]).max(axis=0)


@pytest.mark.parametrize(("amplitude", "frequency"), [(0.02, 0.3), (0.1, 0.1), (0.15, 0.3)])
def test_the_predicted_turn_rates_bound_the_simulated_ones_on_a_chain_of_eight(
    amplitude, frequency
):
    response = frequency_response(CHAIN, 0.5, frequency)
    predicted = amplitude * response.turn_gain
    trajectory, measured = _steady_peaks(CHAIN, amplitude, frequency)
    ratio = measured / predicted
    # Linear: exact for small disturbances (to 0.1 %), an upper bound (within 0.2 %, the
    # nonlinearity's), and sharp: never more than 3 times the truth on this chain.
    assert (ratio <= 1.002).all() and (ratio >= 1 / 3).all()
    if amplitude <= 0.02:
        assert ratio.min() > 0.99
    # The gains compose along the chain: every link amplifies at 0.3 Hz.
    assert (np.diff(response.turn_gain) > 0).all()
    # Leader disturbances do not reach the shape errors: the laws feed velocities forward.
    assert response.shape_gain.max() < 1e-9
    assert np.abs(shape_errors(CHAIN, trajectory)).max() < 1e-6


def _vs():
    star = replace(v_formation(12), v_max=1.5, w_max=3.0)
    chained = Formation(
        "R0",
        tuple(
            Follower(f.name, LPsiLaw("R0" if i < 2 else f"R{i - 1}", 1.0, f.law.psi))
            for i, f in enumerate(star.followers)
        ),
        star.d,
        v_max=1.5,
        w_max=3.0,
    )
    return star, chained


def test_the_analysis_tells_a_chained_v_from_a_star_v():
    """The README's case: a disturbance grows towards a chained V's arm tips (depth 6) until
    their commands saturate; the same V as a star (every robot on the lead robot) keeps it."""
    star, chained = _vs()
    amplitude, frequency = 0.1, 0.2
    safe = frequency_response(star, 0.5, frequency).saturating_amplitude.min()
    weak = frequency_response(chained, 0.5, frequency).saturating_amplitude.min()
    assert weak < amplitude < safe
    for formation, saturates in ((star, False), (chained, True)):
        motion = OscillatingMotion(0.5, amplitude, frequency)
        trajectory = Simulator(formation).run(motion, nominal(formation), 0.01, 4000)
        seconds = max(saturated_time(trajectory, formation.v_max, formation.w_max).values())
        assert (seconds > 1.0) is saturates


def test_formation_analyze_prints_writes_and_refuses(tmp_path, capsys):
    assert main(["analyze", "lines_and_arcs", "--json", "--disturbance", "0.1,0.2"]) == 0
    data = json.loads(capsys.readouterr().out)
    assert [f["name"] for f in data["followers"]] == ["R2", "R3", "R4"]
    assert data["followers"][2]["depth"] == 2 and data["rate_hz"] == 50.0
    # Sampled at 50 Hz, the held commands excite the shape errors a little (continuous: none).
    assert 1e-5 < data["followers"][2]["shape_gain_m_or_rad_per_rad_s"] < 1e-2
    out = tmp_path / "analysis"
    assert main(["analyze", "obstacle_line", "--out", str(out)]) == 0
    assert (out / "analysis.json").exists() and (out / "analysis.png").stat().st_size > 10_000
    with pytest.raises(SystemExit) as exit_:
        main(["analyze", "lines_and_arcs", "--disturbance", "nan,1"])
    assert exit_.value.code == 2


SAMPLED = Formation(
    "R0",
    (
        Follower("R1", LPsiLaw("R0", 1.0, 2.6)),
        Follower("R2", LPsiLaw("R0", 1.0, -2.6)),
        Follower("R3", LLaw(("R1", "R2"), (1.0, 1.0))),
        Follower("R4", LPsiLaw("R3", 0.8, np.pi)),
    ),
    0.2,
    v_max=1.5,
    w_max=3.0,
)


def _fit(t: np.ndarray, signal: np.ndarray, frequency: float) -> np.ndarray:
    """Per column of ``signal``, the amplitude of its part at ``frequency`` (least squares)."""
    phase = 2 * np.pi * frequency * t
    basis = np.stack([np.sin(phase), np.cos(phase), np.ones_like(t)], axis=1)
    coefficients, *_ = np.linalg.lstsq(basis, signal, rcond=None)
    return np.hypot(coefficients[0], coefficients[1])


@pytest.mark.parametrize(("rate", "frequency"), [(10.0, 0.3), (20.0, 0.8), (50.0, 0.5)])
def test_the_sampled_analysis_predicts_the_loop_as_it_runs(rate, frequency):
    """At a control rate the commands are held between ticks: the shape errors are excited
    (not in continuous time), and the analysis of the sampled loop predicts both them and the
    turn rates, checked by simulating the loop as the robots run it."""
    amplitude, dt = 0.02, 0.01
    response = frequency_response(SAMPLED, 0.5, frequency, rate=rate)
    motion = DrivenMotion(OscillatingMotion(0.5, amplitude, frequency), rate=rate)
    run = Simulator(SAMPLED, LoopSettings(rate=rate)).run(motion, nominal(SAMPLED), dt, 8000)
    ticks = round(1 / (rate * dt))
    steady = slice(4000, None, ticks)
    t = run.t[steady]
    turn = _fit(t, run.control[steady, 1:, 1], frequency)
    np.testing.assert_allclose(turn, amplitude * response.turn_gain, rtol=0.02)
    errors = shape_errors(SAMPLED, run)[steady].reshape(len(t), -1)
    shape = _fit(t, errors, frequency).reshape(-1, 2)
    predicted = amplitude * response.shape_gain
    big = predicted > 1e-3 * predicted.max()
    np.testing.assert_allclose(shape[big], predicted[big], rtol=0.1)
    continuous = frequency_response(SAMPLED, 0.5, frequency)
    assert continuous.shape_gain.max() < 1e-9 < response.shape_gain.max()


@pytest.mark.parametrize("disturbance", ["1e-300,1e-300", "1e308,1e308", "0.1,1e9", "1e9,0.1"])
def test_an_extreme_disturbance_is_refused_naming_it(disturbance, capsys):
    """NaN gains before (and an exit 1 with --out)."""
    with pytest.raises(SystemExit) as exit_:
        main(["analyze", "lines_and_arcs", "--json", "--disturbance", disturbance])
    assert exit_.value.code == 2
    err = capsys.readouterr().err
    assert "--disturbance" in err and len(err.strip().splitlines()) == 1


UNITS = ("_hz", "_rad_s", "_m_s", "_s", "_ratio", "_per_rad_s", "_ticks")
UNITLESS = {"scenario", "name", "depth", "saturates", "string_stable", "followers", "min_sin_gap"}


def test_every_json_quantity_names_its_unit(capsys):
    """Keys such as "frequency" and "amplitude" carried no unit."""
    assert main(["analyze", "lines_and_arcs", "--json"]) == 0
    data = json.loads(capsys.readouterr().out)
    keys = set(data) | {k for f in data["followers"] for k in f}
    assert {"frequency_hz", "amplitude_rad_s", "safe_amplitude_rad_s", "v_m_s"} <= keys
    assert all(k in UNITLESS or k.endswith(UNITS) for k in keys), sorted(keys)
    assert data["peak_search_hz"][1] <= 25.0


def test_a_sampled_loop_is_analysed_below_its_nyquist_frequency(capsys):
    """At 50 Hz R2's link peaked at 31.6 Hz, above the 25 Hz the loop can tell apart; and a
    disturbance above it is refused, naming --disturbance."""
    assert main(["analyze", "lines_and_arcs", "--json"]) == 0
    data = json.loads(capsys.readouterr().out)
    assert data["rate_hz"] == 50.0
    assert all(f["link_peak_frequency_hz"] <= 25.0 for f in data["followers"])
    assert all(f["path_peak_frequency_hz"] <= 25.0 for f in data["followers"])
    assert main(["analyze", "lines_and_arcs"]) == 0
    assert "up to the Nyquist frequency of the loop sampled at 50 Hz" in capsys.readouterr().out
    with pytest.raises(ScenarioError, match="above the Nyquist frequency, 25 Hz"):
        analyze_scenario(load_scenario("lines_and_arcs"), 0.1, 30.0)


@pytest.mark.parametrize("frequency", [0.2, 3.0, 20.0])
@pytest.mark.parametrize("extra", ["", "\n[sensing]\ndelay = 2\n"])
def test_the_peaks_bound_every_gain_reported_beside_them(frequency, extra, tmp_path):
    """At 20 Hz R2's ω gain, 3.938, was above its "link peak", 3.686: the gain came from the
    sampled loop, the peak from the continuous one. Both from one model now: a path's peak
    bounds its follower's gain, a first link's peak too."""
    path = tmp_path / "s.toml"
    path.write_text(builtin_text()["lines_and_arcs"] + extra)
    analysis = analyze_scenario(load_scenario(path), 0.1, frequency)
    r, string = analysis.response, analysis.string
    assert (r.turn_gain <= string.path_peak * (1 + 1e-12)).all()
    first = r.depth == 1
    assert (r.turn_gain[first] <= string.link_peak[first] * (1 + 1e-12)).all()


def _chain(links, rate, d=0.1):
    head = (
        f'name = "chain"\nduration = 10.0\ndt = 0.02\n[robot]\nd = {d}\nradius = 0.05\n'
        f"v_max = 2.0\nw_max = 4.0\nrate = {rate}\n"
        '[leader]\nname = "R0"\nstart = [0.0, 0.0, 0.0]\nv = 0.5\nw = 0.0\n'
    )
    law = 'law = "l-psi"\nl = 0.5\npsi = 2.5'
    rows = [
        f'[[followers]]\nname = "R{i}"\nleader = "R{i - 1}"\n{law}' for i in range(1, links + 1)
    ]
    return head + "\n".join(rows) + "\n"


def test_a_forty_link_chain_has_sound_gains(tmp_path):
    """Its deep followers' gains were rounding (0 at R38, 1e9 at R40), their saturating
    amplitudes negative, with numpy's overflow warning: each link multiplies the gain by the
    same factor on a uniform chain, and no amplitude is negative."""
    path = tmp_path / "chain.toml"
    path.write_text(_chain(40, 50.0))
    formation = load_scenario(path).formation
    with warnings.catch_warnings():
        warnings.simplefilter("error")
        for rate in (None, 50.0):
            response = frequency_response(formation, 0.5, 0.2, rate=rate)
            ratios = response.turn_gain[1:] / response.turn_gain[:-1]
            np.testing.assert_allclose(ratios, ratios[-1], rtol=1e-6)
            assert (response.saturating_amplitude > 0).all()
            # the nominal commands are the straight run's: all the room is the limits'
            np.testing.assert_allclose(
                response.saturating_amplitude[0] * response.turn_gain[0], 4.0, rtol=1e-9
            )
        string = string_stability(formation, 0.5, np.logspace(-3, np.log10(25), 60))
    assert (string.link_peak > 1).all() and np.isfinite(string.path_peak).all()
    # it saturates at any amplitude the search tries, and says so rather than "0 rad/s"
    with warnings.catch_warnings():
        warnings.simplefilter("error")
        lines = analysis_table(analyze_scenario(load_scenario(path), 0.1, 0.2)).splitlines()
    assert any(line.startswith("safe leader amplitude: none, saturating down to") for line in lines)
    peaks = string.path_peak
    np.testing.assert_allclose(peaks[1:] / peaks[:-1], string.link_peak[1:], rtol=1e-6)


def test_a_chain_amplifying_beyond_floating_point_is_refused_saying_so(tmp_path, capsys):
    """×265 a link at 25 Hz (l/d = 250), 150 links overflow 1e308: one line, exit 2."""
    path = tmp_path / "chain.toml"
    path.write_text(_chain(150, 50.0, d=0.002))
    assert main(["analyze", str(path)]) == 2
    err = capsys.readouterr().err.strip().splitlines()
    assert len(err) == 1 and "overflow" in err[0] and "followers" in err[0], err


def test_the_documented_json_keys_are_the_written_ones(capsys):
    """docs/stability.md lists analysis.json's keys: every one written is listed there."""
    assert main(["analyze", "lines_and_arcs", "--json"]) == 0
    data = json.loads(capsys.readouterr().out)
    doc = (Path(__file__).resolve().parent.parent / "docs" / "stability.md").read_text()
    table = {k for line in doc.splitlines() if line.startswith("| `") for k in _codes(line)}
    written = set(data) | {k for f in data["followers"] for k in f} | {"followers[]"}
    assert written - {"followers"} <= table, sorted(written - table)


def _codes(line):
    """The `code` spans of a table row's first cell."""
    return line.split("|")[1].replace("`", " ").replace(",", " ").split()

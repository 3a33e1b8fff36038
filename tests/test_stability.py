"""The leader-to-formation analysis (``formation analyze``) against simulation: its linearised
gains predict the followers' turn rates, leader disturbances leave the shape errors alone, and
it tells a chained V, which saturates, from a star V, which does not."""

import json
from dataclasses import replace

import numpy as np
import pytest
from formation.control import Follower, Formation, LPsiLaw, Simulator
from formation.control.analysis.shape import shape_errors
from formation.control.analysis.stability import analyse, nominal
from formation.control.model.leader import OscillatingMotion
from formation.scenarios.cli import main
from formation.scenarios.compare import v_formation
from formation.scenarios.events import saturated_time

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
    response = analyse(CHAIN, 0.5, frequency)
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
    safe = analyse(star, 0.5, frequency).saturating_amplitude.min()
    weak = analyse(chained, 0.5, frequency).saturating_amplitude.min()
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
    assert data["followers"][2]["depth"] == 2 and data["followers"][2]["shape_gain"] < 1e-9
    out = tmp_path / "analysis"
    assert main(["analyze", "obstacle_line", "--out", str(out)]) == 0
    assert (out / "analysis.json").exists() and (out / "analysis.png").stat().st_size > 10_000
    with pytest.raises(SystemExit) as exit_:
        main(["analyze", "lines_and_arcs", "--disturbance", "nan,1"])
    assert exit_.value.code == 2

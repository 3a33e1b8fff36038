"""The run's line on the safety filter: off, on and never acting, or on whom it acted, its
largest change and who braked when (crossing_turn's "on, never acted" read as "off")."""

from formation.scenarios.cli import main
from formation.scenarios.report.summary import Acted, Intervention


def test_the_line_tells_off_from_on_and_never_acting():
    assert Intervention(False, 0, 0).line() == "safety filter: off"
    assert Intervention(True, 0, 0).line() == "safety filter: on, acted on nobody"


def test_the_line_names_whom_it_acted_on_and_who_braked_when():
    robots = {
        "R1": Acted(3, 5.6, 5.7, 5.68, -0.12, 0.3),
        "R4": Acted(2, 7.1, 7.2, 7.1, -0.2, 0.0, 2, 7.1, 7.2),
    }
    said = Intervention(True, 4, 2, 5.6, 7.2, "R1", 5.68, -0.12, 0.3, robots).line()
    assert said.startswith("safety filter: on, acted on R1, R4 at 4 samples")
    assert "largest change R1 at 5.68 s (dv -0.120 m/s, dw +0.300 rad/s)" in said
    assert said.endswith("no safe command, braked: R4 2 samples, 7.1 to 7.2 s")


def test_formation_run_prints_the_line(tmp_path, capsys):
    out = tmp_path / "out"
    assert main(["run", "crossing_turn", "--out", str(out), "--no-plots"]) == 0
    assert capsys.readouterr().out.splitlines()[-1] == "safety filter: on, acted on nobody"

"""What a newcomer ran into: a file in the working directory named like a built-in scenario,
compare's ratio with builds depending on the order of its rows, a limit printed as exceeded by
a rounding error, and an edited output folder that --force refused with no way out."""

import dataclasses
import json

import pytest
from fixtures import USER_SCENARIO

from formation.scenarios import load_scenario, run
from formation.scenarios.cli import main
from formation.scenarios.spec.load import read_scenario_text


def test_a_file_named_like_a_built_in_does_not_hide_it(tmp_path, monkeypatch, capsys):
    """A file ./lines_and_arcs (no extension) was read in place of the built-in, silently."""
    monkeypatch.chdir(tmp_path)
    (tmp_path / "lines_and_arcs").write_text(USER_SCENARIO)
    with pytest.warns(UserWarning, match="is the built-in scenario"):
        text, source = read_scenario_text("lines_and_arcs")
    assert source == "lines_and_arcs.toml" and 'name = "lines_and_arcs"' in text
    assert main(["run", "lines_and_arcs", "--no-plots", "--out", "o"]) == 0
    captured = capsys.readouterr()
    assert captured.out.startswith("lines_and_arcs: 4 robots")
    assert (
        "'lines_and_arcs' is the built-in scenario; the file 'lines_and_arcs' here is not read"
        in (captured.err)
    )
    assert "write ./lines_and_arcs to read it" in captured.err


def test_a_path_reads_the_file_even_with_a_built_in_name(tmp_path, monkeypatch):
    monkeypatch.chdir(tmp_path)
    (tmp_path / "lines_and_arcs").write_text(USER_SCENARIO)
    text, source = read_scenario_text("./lines_and_arcs")
    assert source == "lines_and_arcs" and 'name = "user"' in text
    from formation.scenarios.spec.load import looks_like_path

    assert looks_like_path("lines_and_arcs.toml") and looks_like_path("a/b")
    assert not looks_like_path("lines_and_arcs")


def test_a_limit_met_to_rounding_is_not_beyond_it(tmp_path, monkeypatch, capsys):
    """lines_and_arcs' followers accelerate at a_max = 2 m/s², which summary.json records as
    2.0000000000000018 (|Δv|/T); compared with the stated tolerance that is at the limit, and
    only a real excess is reported, its value printed to the tolerance."""
    from formation.scenarios.report.findings import LIMIT_TOLERANCE, over_limits
    from formation.scenarios.report.summary import Limits

    monkeypatch.chdir(tmp_path)
    assert main(["run", "lines_and_arcs", "--no-plots", "--json", "--out", "o"]) == 0
    summary = json.loads((tmp_path / "o" / "summary.json").read_text())
    raw = max(m["max_abs_a"] for m in summary["motion"].values())
    assert raw > summary["limits"]["a_max_m_per_s2"] == 2.0  # kept raw: a hair above
    assert "beyond" not in capsys.readouterr().err
    result = run(load_scenario("lines_and_arcs"))
    assert over_limits(result.summary.motion, result.summary.limits) == []
    tighter = dataclasses.replace(result.summary.limits, a_max_m_per_s2=raw / (1 + 2e-9))
    (first, *_) = over_limits(result.summary.motion, tighter)
    assert str(first).endswith("max_abs_a 2 m/s² is beyond a_max = 1.999999996 m/s²")
    assert LIMIT_TOLERANCE == 1e-9 and isinstance(tighter, Limits)


def test_an_edited_output_is_refused_with_what_to_do(tmp_path, monkeypatch, capsys):
    """Even --force refused a folder in which one had edited summary.json, and said only
    "nothing was changed"; now it says what to do, and doing it works."""
    monkeypatch.chdir(tmp_path)
    run_it = ["run", "lines_and_arcs", "--no-plots", "--out", "o", "--force"]
    assert main(run_it) == 0
    (tmp_path / "o" / "summary.json").write_text("{}  # my notes\n")
    capsys.readouterr()
    assert main(run_it) == 2
    err = capsys.readouterr().err
    assert "'summary.json', changed since formation wrote it" in err
    assert "even with --force" in err and "move the file out of the folder" in err
    (tmp_path / "o" / "summary.json").rename(tmp_path / "my-summary.json")
    assert main(run_it) == 0
    assert (tmp_path / "my-summary.json").read_text() == "{}  # my notes\n"
    (tmp_path / "o" / "notes.txt").write_text("mine")
    assert main(run_it) == 2
    assert "move it out of the folder, or choose another --out" in capsys.readouterr().err

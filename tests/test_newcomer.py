"""What a newcomer ran into: a file in the working directory named like a built-in scenario,
compare's ratio with builds depending on the order of its rows, a limit printed as exceeded by
a rounding error, and an edited output folder that --force refused with no way out."""

import pytest
from fixtures import USER_SCENARIO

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

"""Symbolic links planted in an output folder or beside it: nothing is ever deleted through a
link. A path beyond a link is never formation's (as git says, "beyond a symbolic link"); a link
in an output is refused; a link named like a staging folder is left alone, and what it points
to untouched."""

import json
import os
import subprocess
import sys
from pathlib import Path

import pytest
from commands import one_line_error, write_scenario
from fixtures import SMALL_SCENARIO

from formation.scenarios.cli import main
from formation.scenarios.report import folders
from formation.scenarios.report.folders import MANIFEST, Command, write_folder
from formation.scenarios.report.records import record
from formation.scenarios.spec.errors import ScenarioError


def _write(folder: Path) -> None:
    (folder / "summary.json").write_text('{"ok": true}\n')
    (folder / "figures").mkdir()
    (folder / "figures" / "paths.png").write_bytes(b"png" * 100)


def _dead_pid() -> int:
    dead = subprocess.Popen([sys.executable, "-c", "pass"])
    dead.wait()
    return dead.pid


def _elsewhere(tmp_path: Path) -> Path:
    """A folder of the user's outside any output, holding their thesis."""
    elsewhere = tmp_path / "elsewhere"
    elsewhere.mkdir()
    (elsewhere / "thesis.tex").write_text("years of work")
    return elsewhere


def _forge(out: Path, names: dict[str, Path]) -> None:
    """List each of ``names`` in ``out``'s manifest, recorded as the file it stands for."""
    manifest = json.loads((out / MANIFEST).read_text())
    for name, path in names.items():
        manifest["files"].append(name)
        manifest["records"][name] = record(path)
    (out / MANIFEST).write_text(json.dumps(manifest))


@pytest.mark.parametrize("link", ["sub", "figures/sub"])
def test_a_forged_manifest_never_deletes_through_a_listed_link(tmp_path, capsys, link):
    """The manifest lists ``sub -> elsewhere`` and ``sub/thesis.tex`` with the thesis's size
    and SHA-256: the next run exited 0 and the thesis was gone."""
    elsewhere = _elsewhere(tmp_path)
    scenario = write_scenario(tmp_path, SMALL_SCENARIO)
    out = tmp_path / "out"
    assert main(["run", str(scenario), "--out", str(out), "--no-plots"]) == 0
    (out / link).parent.mkdir(exist_ok=True)
    (out / link).symlink_to(elsewhere)
    _forge(out, {link: out / link, f"{link}/thesis.tex": elsewhere / "thesis.tex"})
    assert main(["run", str(scenario), "--out", str(out), "--no-plots"]) == 2
    assert "symbolic link" in one_line_error(capsys)
    assert (elsewhere / "thesis.tex").read_text() == "years of work"
    assert (out / link).is_symlink()


def test_a_link_listed_as_a_file_is_refused_and_kept(tmp_path):
    elsewhere = _elsewhere(tmp_path)
    out = tmp_path / "o"
    write_folder(out, _write, Command.RUN)
    (out / "mine").symlink_to(elsewhere / "thesis.tex")
    _forge(out, {"mine": out / "mine"})
    with pytest.raises(ScenarioError, match="symbolic link"):
        write_folder(out, _write, Command.RUN)
    assert (out / "mine").is_symlink() and (elsewhere / "thesis.tex").exists()


def _important(tmp_path: Path) -> Path:
    """An earlier formation output elsewhere, the target of the planted link."""
    important = tmp_path / "results" / "important"
    write_folder(important, _write, Command.RUN)
    return important


def _contents(folder: Path) -> dict[str, bytes]:
    return {str(p.relative_to(folder)): p.read_bytes() for p in folder.rglob("*") if p.is_file()}


@pytest.mark.parametrize("suffix", ["", "-old"])
def test_a_planted_staging_link_leaves_its_target_whole(tmp_path, suffix):
    """``ln -s ~/results/important DIR/.out.formation-staging-<dead pid>-deadbeef``, then a
    run into ``DIR/out``: every file of ``important`` was deleted."""
    important = _important(tmp_path)
    before = _contents(important)
    place = tmp_path / "dir"
    place.mkdir()
    planted = place / f".out.formation-staging-{_dead_pid()}-deadbeef{suffix}"
    planted.symlink_to(important)
    write_folder(place / "out", _write, Command.RUN)
    assert _contents(important) == before
    assert planted.is_symlink()  # not ours: left where it is, as it is


def test_a_link_inside_a_stale_staging_folder_is_never_followed(tmp_path):
    """A stale staging folder whose forged manifest lists files beyond a link inside it."""
    important = _important(tmp_path)
    before = _contents(important)
    place = tmp_path / "dir"
    place.mkdir()
    stale = place / f".out.formation-staging-{_dead_pid()}-0badc0de"
    stale.mkdir()
    (stale / "sub").symlink_to(important)
    names = {"sub": stale / "sub"}
    names.update({f"sub/{name}": important / name for name in before})
    records = {name: record(path) for name, path in names.items()}
    manifest = {"command": "run", "files": list(names), "records": records}
    (stale / MANIFEST).write_text(json.dumps(manifest))
    write_folder(place / "out", _write, Command.RUN)
    assert _contents(important) == before


def test_a_holder_swapped_for_a_link_after_the_check_is_never_followed(tmp_path, monkeypatch):
    """The old output's ``figures`` folder is replaced by a link to a copy elsewhere between
    the last check and the swap: deleting the old output went through the link."""
    out = tmp_path / "o"
    write_folder(out, _write, Command.RUN)
    copy = tmp_path / "copy"
    copy.mkdir()
    (copy / "paths.png").write_bytes((out / "figures" / "paths.png").read_bytes())
    swap = folders.swap_in

    def late_link(staging: Path, target: Path) -> Path | None:
        (target / "figures" / "paths.png").unlink()
        (target / "figures").rmdir()
        (target / "figures").symlink_to(copy)
        return swap(staging, target)

    monkeypatch.setattr(folders, "swap_in", late_link)
    write_folder(out, _write, Command.RUN)
    assert (copy / "paths.png").read_bytes() == b"png" * 100


def test_a_manifest_that_is_a_link_is_not_read(tmp_path, capsys):
    """An output whose manifest is a link to another output's manifest is not formation's."""
    important = _important(tmp_path)
    out = tmp_path / "o"
    out.mkdir()
    (out / "summary.json").write_bytes((important / "summary.json").read_bytes())
    (out / MANIFEST).symlink_to(important / MANIFEST)
    with pytest.raises(ScenarioError, match="not written by formation"):
        write_folder(out, _write, Command.RUN)
    assert (out / "summary.json").exists()
    assert os.path.islink(out / MANIFEST)


def test_a_leftover_moves_into_the_new_output_only_where_its_name_is_free(tmp_path):
    """Moving the user's file out of the old output looked, then renamed: a file written to
    the new output's same name in between was replaced. The move is now one step."""
    from formation.scenarios.report.opened import opened_folder
    from formation.scenarios.report.swap import move_unless_taken

    old, new = tmp_path / "old", tmp_path / "new"
    old.mkdir()
    new.mkdir()
    (old / "notes.txt").write_text("old notes")
    (new / "notes.txt").write_text("new notes")
    (new / "dangling").symlink_to(tmp_path / "nowhere")
    (old / "dangling").write_text("mine")
    with opened_folder(old) as fd:
        for name in ("notes.txt", "dangling"):
            with pytest.raises(FileExistsError):
                move_unless_taken(fd, name, new / name)
        (old / "free.txt").write_text("free")
        move_unless_taken(fd, "free.txt", new / "free.txt")
    assert (old / "notes.txt").read_text() == "old notes"
    assert (new / "notes.txt").read_text() == "new notes"
    assert (old / "dangling").read_text() == "mine" and (new / "dangling").is_symlink()
    assert (new / "free.txt").read_text() == "free" and not (old / "free.txt").exists()


def test_a_manifest_too_large_to_be_formations_is_no_manifest(tmp_path, monkeypatch):
    out = tmp_path / "o"
    write_folder(out, _write, Command.RUN)
    monkeypatch.setattr(folders, "_MANIFEST_BYTES", (out / MANIFEST).stat().st_size - 1)
    with pytest.raises(ScenarioError, match="not written by formation"):
        write_folder(out, _write, Command.RUN)

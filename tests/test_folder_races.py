"""Output folders under attack, at the library level so that each race runs 50 times: a file
written into the old output at any moment of a replacement is never lost, a run killed at any
moment leaves nothing behind the next run does not clean, and a forged or edited manifest
deletes nothing that is not still the file formation wrote."""

import contextlib
import json
import os
import random
import shutil
import signal
import threading
import time
from pathlib import Path

import pytest

from formation.scenarios.report.folders import MANIFEST, Command, write_folder
from formation.scenarios.report.records import record
from formation.scenarios.spec.errors import ScenarioError

TRIALS = 50


def _write(folder: Path) -> None:
    (folder / "summary.json").write_text('{"ok": true}\n')
    (folder / "figures").mkdir()
    (folder / "figures" / "paths.png").write_bytes(os.urandom(4096))


def _whole(out: Path) -> None:
    manifest = json.loads((out / MANIFEST).read_text())
    present = sorted(
        str(p.relative_to(out)) for p in out.rglob("*") if p.is_file() and p.name != MANIFEST
    )
    assert sorted(manifest["files"]) == [f for f in present if f in manifest["files"]]


def test_a_file_written_at_any_moment_of_a_replacement_is_never_lost(tmp_path):
    out = tmp_path / "o"
    write_folder(out, _write, Command.RUN)
    rng = random.Random(7)
    for trial in range(TRIALS):
        name = f"precious-{trial}.txt"
        delay = rng.uniform(0.0, 0.004)

        def late(name: str = name, delay: float = delay) -> None:
            time.sleep(delay)
            (out / name).write_text("mine")

        writer = threading.Thread(target=late)
        writer.start()
        with contextlib.suppress(ScenarioError):  # refused: it was there before the last check
            write_folder(out, _write, Command.RUN)
        writer.join()
        found = [p for p in tmp_path.rglob(name)]
        assert [p.read_text() for p in found] == ["mine"], trial
        for p in found:  # the user takes it away again, so the next trial may replace `o`
            p.unlink()
        _whole(out)
    leftovers = sorted(p.name for p in tmp_path.iterdir() if p.name != "o")
    assert all(not any(Path(tmp_path, p).iterdir()) for p in leftovers) or leftovers == []


@pytest.mark.skipif(not hasattr(os, "fork"), reason="needs fork")
def test_a_run_killed_at_any_moment_leaves_nothing_the_next_does_not_clean(tmp_path):
    out = tmp_path / "o"
    write_folder(out, _write, Command.RUN)
    rng = random.Random(11)
    for trial in range(TRIALS):
        pid = os.fork()
        if pid == 0:  # the run: replace `o` again and again until killed
            try:
                while True:
                    write_folder(out, _write, Command.RUN)
            finally:
                os._exit(0)
        time.sleep(rng.uniform(0.0, 0.03))
        os.kill(pid, signal.SIGKILL)
        os.waitpid(pid, 0)
        write_folder(out, _write, Command.RUN)  # the next run
        left = {
            str(p.relative_to(tmp_path)): (p.read_text()[:300] if p.name == MANIFEST else "")
            for p in tmp_path.rglob("*")
            if not str(p.relative_to(tmp_path)).startswith("o")
        }
        assert sorted(p.name for p in tmp_path.iterdir()) == ["o"], (trial, left)
        _whole(out)


def test_an_edited_output_is_refused_and_kept(tmp_path):
    out = tmp_path / "o"
    write_folder(out, _write, Command.RUN)
    (out / "summary.json").write_text("my notes")
    with pytest.raises(ScenarioError, match="changed since formation wrote it"):
        write_folder(out, _write, Command.RUN)
    assert (out / "summary.json").read_text() == "my notes"


def _list_in_manifest(out: Path, name: str, record: list[object] | None = None) -> None:
    """Forge ``out``'s manifest: ``name`` listed as written, with ``record`` if given."""
    manifest = json.loads((out / MANIFEST).read_text())
    manifest["files"].append(name)
    if record is not None:
        manifest["records"][name] = record
    (out / MANIFEST).write_text(json.dumps(manifest))


def test_a_forged_manifest_deletes_nothing_it_did_not_write(tmp_path):
    out = tmp_path / "o"
    write_folder(out, _write, Command.RUN)
    (out / "thesis.tex").write_text("years of work")
    _list_in_manifest(out, "thesis.tex", [13, "0" * 64])
    with pytest.raises(ScenarioError, match="changed since"):
        write_folder(out, _write, Command.RUN)
    assert (out / "thesis.tex").read_text() == "years of work"


def test_a_manifest_that_lists_a_path_outside_is_not_ours(tmp_path):
    out = tmp_path / "o"
    write_folder(out, _write, Command.RUN)
    (tmp_path / "outside.txt").write_text("keep")
    _list_in_manifest(out, "../outside.txt")
    with pytest.raises(ScenarioError, match="not written by formation"):
        write_folder(out, _write, Command.RUN)
    assert (tmp_path / "outside.txt").read_text() == "keep"


def test_an_output_of_an_older_formation_is_refused_untouched(tmp_path):
    out = tmp_path / "o"
    out.mkdir()
    (out / "summary.json").write_text("{}")
    (out / MANIFEST).write_text(json.dumps({"command": "run", "files": ["summary.json"]}))
    with pytest.raises(ScenarioError, match="older formation"):
        write_folder(out, _write, Command.RUN)
    assert (out / "summary.json").read_text() == "{}"


def test_an_interrupt_while_the_old_output_is_deleted_waits_until_it_is_gone(tmp_path, monkeypatch):
    """Deleting the old output hashes each file first; an interrupt in the middle left its
    remains beside the new output (seen on a loaded machine). It now waits for the clean-up."""
    from formation.scenarios.report import folders

    out = tmp_path / "o"
    write_folder(out, _write, Command.RUN)

    class Stop(Exception):
        pass

    def stop(signum: int, frame: object) -> None:
        raise Stop

    real, sent = folders.unlink_if_matches, []

    def interrupting(*args: object) -> bool:
        if not sent:
            sent.append(True)
            os.kill(os.getpid(), signal.SIGINT)
        return real(*args)  # type: ignore[arg-type]

    monkeypatch.setattr(folders, "unlink_if_matches", interrupting)
    previous = signal.signal(signal.SIGINT, stop)
    try:
        with pytest.raises(Stop):
            write_folder(out, _write, Command.RUN)
    finally:
        signal.signal(signal.SIGINT, previous)
    assert sent and sorted(p.name for p in tmp_path.iterdir()) == ["o"]
    _whole(out)


@pytest.mark.parametrize("when", ["the first manifest", "the staging folder"])
def test_an_interrupt_before_the_first_manifest_leaves_no_staging_folder(
    tmp_path, monkeypatch, when
):
    """A SIGINT under load landed while the staging folder's first manifest was being
    written: the clean-up went by the manifest, found none, and left the folder beside the
    output (tests/test_folders.py's interrupt loop, once in five runs)."""
    import formation.scenarios.report.folders as folders

    out = tmp_path / "out"
    write_folder(out, _write, Command.RUN)
    real_json, real_mkdir = folders.write_json, Path.mkdir

    def interrupted_json(path, data):  # type: ignore[no-untyped-def]
        (path.parent / f".{MANIFEST}.part-1").write_text("{")
        raise KeyboardInterrupt

    def interrupted_mkdir(self, *args, **kwargs):  # type: ignore[no-untyped-def]
        real_mkdir(self, *args, **kwargs)
        if folders._STAGING in self.name:
            raise KeyboardInterrupt

    if when == "the first manifest":
        monkeypatch.setattr(folders, "write_json", interrupted_json)
    else:
        monkeypatch.setattr(Path, "mkdir", interrupted_mkdir)
    with pytest.raises(KeyboardInterrupt):
        write_folder(out, _write, Command.RUN)
    monkeypatch.setattr(folders, "write_json", real_json)
    assert sorted(p.name for p in tmp_path.iterdir()) == ["out"]


def test_a_check_never_reads_one_runs_manifest_and_the_next_runs_files(tmp_path, monkeypatch):
    """Four runs into one folder: one exited 2, "holds 'summary.json', changed since formation
    wrote it". Its first check, unlocked, read the manifest of one output and then the files
    of the next, swapped in by another run between the two reads. The check now holds the
    lock the swap takes."""
    from formation.scenarios.report import folders

    out = tmp_path / "o"

    def numbered(n: int):
        def write(folder: Path) -> None:
            (folder / "summary.json").write_text(f'{{"run": {n}}}\n')

        return write

    write_folder(out, numbered(0), Command.RUN)
    read = folders._manifest
    other: list[threading.Thread] = []

    def slow(folder: Path):  # another run swaps its output in right after this read
        found = read(folder)
        if folder == out and not other:
            other.append(
                threading.Thread(target=write_folder, args=(out, numbered(1), Command.RUN))
            )
            other[0].start()
            time.sleep(0.5)
        return found

    monkeypatch.setattr(folders, "_manifest", slow)
    folders.check_target(out, Command.RUN)  # ScenarioError before: the files had changed
    other[0].join()
    assert json.loads((out / "summary.json").read_text()) == {"run": 1}


def _contents(folder: Path) -> dict[str, bytes]:
    return {str(p.relative_to(folder)): p.read_bytes() for p in folder.rglob("*") if p.is_file()}


def _important(tmp_path: Path) -> Path:
    """An earlier output of the user's, away from the folder under attack."""
    important = tmp_path / "important"
    write_folder(important, _write, Command.RUN)
    return important


def _plant(out: Path, important: Path, kind: int, trial: int) -> None:
    """A link into ``important`` planted in ``out``: a new one, or one swapped in for its
    ``figures`` folder, or in for the folder itself."""
    with contextlib.suppress(OSError):  # the run moved things away first: nothing to plant
        if kind == 0:
            (out / f"link-{trial}").symlink_to(important)
        elif kind == 1:
            os.rename(out / "figures", out.parent / f"figures-{trial}")
            (out / "figures").symlink_to(important / "figures")
        else:
            os.rename(out, out.parent / f"moved-{trial}")
            out.symlink_to(important)


def test_a_link_planted_at_any_moment_of_a_replacement_deletes_nothing_through_it(tmp_path):
    important = _important(tmp_path)
    before = _contents(important)
    place = tmp_path / "place"
    out = place / "o"
    rng = random.Random(13)
    for trial in range(TRIALS):
        write_folder(out, _write, Command.RUN)
        delay, kind = rng.uniform(0.0, 0.004), trial % 3
        planter = threading.Thread(target=_plant, args=(out, important, kind, trial))
        timer = threading.Timer(delay, planter.start)
        timer.start()
        with contextlib.suppress(ScenarioError):  # refused: the link was there at a check
            write_folder(out, _write, Command.RUN)
        time.sleep(0.005)
        timer.join()  # under load the timer may not have started the planter yet
        planter.join()
        assert _contents(important) == before, (trial, kind)
        shutil.rmtree(place)  # deletes each link, never what it points to


@pytest.mark.skipif(not hasattr(os, "fork"), reason="needs fork")
def test_links_planted_in_a_killed_runs_leftovers_delete_nothing_through_them(tmp_path):
    """Each kill leaves staging or old folders; links planted in them (``sub`` with a forged
    manifest listing what is beyond it) and beside them (a staging name for ``important``)."""
    important = _important(tmp_path)
    before = _contents(important)
    place = tmp_path / "place"
    place.mkdir()
    out = place / "o"
    write_folder(out, _write, Command.RUN)
    rng = random.Random(17)
    for trial in range(TRIALS):
        pid = os.fork()
        if pid == 0:
            try:
                while True:
                    write_folder(out, _write, Command.RUN)
            finally:
                os._exit(0)
        time.sleep(rng.uniform(0.0, 0.03))
        os.kill(pid, signal.SIGKILL)
        os.waitpid(pid, 0)
        for left in place.glob(".o.formation-staging-*"):
            with contextlib.suppress(OSError):
                _forge_beyond_a_link(left, important)
        (place / f".o.formation-staging-{pid}-{trial:08x}").symlink_to(important)
        write_folder(out, _write, Command.RUN)
        assert _contents(important) == before, trial
        _whole(out)
        for left in place.glob(".o.formation-staging-*"):  # the user clears them away
            if left.is_symlink():
                left.unlink()
            else:
                shutil.rmtree(left)


def _forge_beyond_a_link(folder: Path, important: Path) -> None:
    """Plant ``sub -> important`` in ``folder``, listed in its manifest with what is beyond."""
    (folder / "sub").symlink_to(important)
    names = {f"sub/{name}": important / name for name in _contents(important)}
    records = {name: record(path) for name, path in names.items()}
    manifest = {"command": "run", "files": ["sub", *names], "records": records}
    (folder / MANIFEST).write_text(json.dumps(manifest))

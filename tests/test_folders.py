"""Output folders off the happy path: nothing the run did not write is deleted or replaced,
another command's output needs --force, a killed or interrupted run leaves the old output or
the new one whole, concurrent runs into one folder both succeed, and ``--out ~`` is refused
without walking it."""

import json
import os
import shutil
import signal
import subprocess
import sys
import time
from pathlib import Path

import pytest
from commands import formation_cli, one_line_error, strict_json, write_scenario
from fixtures import SMALL_SCENARIO

from formation.scenarios import load_scenario
from formation.scenarios.cli import main
from formation.scenarios.report import folders
from formation.scenarios.report.folders import MANIFEST
from formation.scenarios.report.records import record


def test_a_foreign_folder_is_never_touched(tmp_path, capsys):
    scenario = write_scenario(tmp_path, SMALL_SCENARIO)
    mine = tmp_path / "mine"
    mine.mkdir()
    (mine / "thesis.tex").write_text("years of work")
    for command in (["run", str(scenario)], ["plan", "parallel_parking"], ["codegen"]):
        assert main([*command, "--out", str(mine), "--force"]) == 2
        assert "not written by formation" in one_line_error(capsys)
    assert sorted(p.name for p in mine.iterdir()) == ["thesis.tex"]
    assert sorted(p.name for p in tmp_path.iterdir()) == ["mine", "s.toml"]


def test_out_dot_in_a_git_checkout_leaves_it_intact(tmp_path):
    subprocess.run(["git", "init", "-q", str(tmp_path)], check=True)
    (tmp_path / "code.py").write_text("print('hi')\n")
    write_scenario(tmp_path, SMALL_SCENARIO)
    before = sorted(str(p.relative_to(tmp_path)) for p in tmp_path.rglob("*"))
    done = formation_cli("run", "s.toml", "--out", ".", "--no-plots", cwd=tmp_path)
    assert done.returncode == 2 and "not written by formation" in done.stderr
    assert sorted(str(p.relative_to(tmp_path)) for p in tmp_path.rglob("*")) == before


def test_another_commands_output_needs_force(tmp_path, capsys):
    out = tmp_path / "out"
    assert main(["codegen", "--out", str(out)]) == 0
    scenario = write_scenario(tmp_path, SMALL_SCENARIO)
    assert main(["run", str(scenario), "--out", str(out), "--no-plots"]) == 2
    assert "formation codegen" in one_line_error(capsys)
    assert main(["run", str(scenario), "--out", str(out), "--no-plots", "--force"]) == 0
    manifest = strict_json(out / MANIFEST)
    assert manifest["command"] == "run"
    assert sorted(manifest["files"]) == ["summary.json", "trajectory.npz"]


@pytest.mark.parametrize("kind", ["symlink", "file", "under a file"])
def test_an_out_that_cannot_be_a_folder_is_refused(tmp_path, capsys, kind):
    scenario = write_scenario(tmp_path, SMALL_SCENARIO)
    target = tmp_path / "target"
    target.mkdir()
    out = tmp_path / "out"
    if kind == "symlink":
        out.symlink_to(target)
    elif kind == "file":
        out.write_text("x")
    else:
        (tmp_path / "plain").write_text("x")
        out = tmp_path / "plain" / "out"
    assert main(["run", str(scenario), "--out", str(out), "--no-plots"]) == 2
    one_line_error(capsys)
    assert not any(target.iterdir())


def test_leftovers_of_a_killed_run_are_cleaned_and_the_umask_is_kept(tmp_path):
    write_scenario(tmp_path, SMALL_SCENARIO)
    dead = subprocess.Popen(["true"])
    dead.wait()
    stale = tmp_path / f".out.formation-staging-{dead.pid}-0badc0de"
    stale.mkdir()
    (stale / MANIFEST).write_text('{"command": "run", "files": [], "staging": true}')
    env = {**os.environ, "MPLBACKEND": "Agg"}
    done = subprocess.run(
        f"umask 027 && {sys.executable} -m formation run s.toml --out out --no-plots",
        shell=True,
        cwd=tmp_path,
        capture_output=True,
        text=True,
        check=False,
        env=env,
    )
    assert done.returncode == 0, done.stderr
    assert not stale.exists()
    assert (tmp_path / "out").stat().st_mode & 0o777 == 0o750
    assert (tmp_path / "out" / "summary.json").stat().st_mode & 0o777 == 0o640


def test_concurrent_runs_into_one_folder_both_succeed(tmp_path):
    write_scenario(tmp_path, SMALL_SCENARIO)
    command = [sys.executable, "-m", "formation", "run", "s.toml", "--out", "out", "--no-plots"]
    runs = [
        subprocess.Popen(command, cwd=tmp_path, stdout=subprocess.PIPE, stderr=subprocess.PIPE)
        for _ in range(4)
    ]
    said = [r.communicate(timeout=120)[1].decode() for r in runs]
    assert [r.returncode for r in runs] == [0, 0, 0, 0], said
    assert sorted(p.name for p in tmp_path.iterdir()) == ["out", "s.toml"]
    strict_json(tmp_path / "out" / "summary.json")


@pytest.fixture(scope="module")
def finished_run(tmp_path_factory: pytest.TempPathFactory) -> Path:
    """A folder holding SMALL_SCENARIO's file and one finished run's output, ``out``."""
    folder = tmp_path_factory.mktemp("finished")
    write_scenario(folder, SMALL_SCENARIO)
    assert formation_cli("run", "s.toml", "--out", "out", cwd=folder).returncode == 0
    return folder


# After the first progress line: simulating, drawing, swapping the folder in, finished.
@pytest.mark.parametrize("delay", [0.0, 0.05, 0.3, 0.7, 1.2, 1.8, 2.6])
def test_an_interrupt_leaves_the_old_or_the_new_output_whole(tmp_path, finished_run, delay):
    """SIGINT at a moment of a run: exit 130 and one line, or a finished run; the folder
    always holds one run's complete files."""
    shutil.copytree(finished_run, tmp_path, dirs_exist_ok=True)
    run = subprocess.Popen(
        [sys.executable, "-m", "formation", "run", "s.toml", "--out", "out"],
        cwd=tmp_path,
        stdout=subprocess.PIPE,
        stderr=subprocess.PIPE,
        text=True,
    )
    assert run.stderr is not None
    first = run.stderr.readline()  # the command is running: its handler is in place
    time.sleep(delay)
    run.send_signal(signal.SIGINT)
    _, rest = run.communicate(timeout=120)
    err = first + rest
    assert run.returncode in (0, 130), err
    assert "Traceback" not in err
    if run.returncode == 130:
        assert err.strip().splitlines()[-1].startswith("formation: interrupted")
    manifest = strict_json(tmp_path / "out" / MANIFEST)
    present = sorted(p.name for p in (tmp_path / "out").iterdir() if p.name != MANIFEST)
    assert present == sorted(manifest["files"])
    strict_json(tmp_path / "out" / "summary.json")
    assert sorted(p.name for p in tmp_path.iterdir()) == ["out", "s.toml"]
    if delay == 0.0:
        assert run.returncode == 130


def test_a_foreign_folder_is_refused_without_being_walked(tmp_path, capsys, monkeypatch):
    """``--out ~`` or ``--out /`` must be refused at once, not after reading every file."""

    big = tmp_path / "home"
    (big / "deep" / "er").mkdir(parents=True)
    (big / "deep" / "er" / "file").write_text("x")
    walked = []
    monkeypatch.setattr(folders, "_files", lambda folder: walked.append(folder) or [])
    scenario = write_scenario(tmp_path, SMALL_SCENARIO)
    assert main(["run", str(scenario), "--out", str(big), "--no-plots"]) == 2
    assert "not written by formation" in one_line_error(capsys)
    assert walked == []


def test_a_folder_named_like_a_builtin_does_not_hide_it(tmp_path, monkeypatch, capsys):
    monkeypatch.chdir(tmp_path)
    (tmp_path / "crossing").mkdir()  # e.g. a run's output folder
    assert load_scenario("crossing").name == "crossing"
    (tmp_path / "other").mkdir()
    assert main(["run", "other", "--out", str(tmp_path / "o"), "--no-plots"]) == 2
    assert "is a folder, not a scenario file" in capsys.readouterr().err


def _places(tmp_path: Path) -> dict[str, Path]:
    (tmp_path / "file").write_text("x")
    (tmp_path / "loop1").symlink_to(tmp_path / "loop2")
    (tmp_path / "loop2").symlink_to(tmp_path / "loop1")
    return {
        "a file on the way": tmp_path / "file" / "x",
        "a looping link on the way": tmp_path / "loop1" / "x",
        "no folder can be made": Path("/proc/self/newdir"),
        "a name too long": tmp_path / ("a" * 300),
        "a name of 200 two-byte letters": tmp_path / ("é" * 200),
    }


@pytest.mark.parametrize(
    "what",
    [
        "a file on the way",
        "a looping link on the way",
        "no folder can be made",
        "a name too long",
        "a name of 200 two-byte letters",
    ],
)
def test_an_out_that_cannot_be_made_is_refused_before_any_work(tmp_path, capsys, what):
    """Refused after planning and the rollout before (with a misleading "File exists"), or an
    exit 1 (ENAMETOOLONG)."""
    out = _places(tmp_path)[what]
    assert main(["run", "lines_and_arcs", "--out", str(out), "--no-plots"]) == 2
    err = capsys.readouterr().err
    assert "simulating" not in err and len(err.strip().splitlines()) == 1 and len(err) < 400
    assert not any(p.name.startswith(".formation-probe") for p in tmp_path.iterdir())


def _fifo(path: Path) -> None:
    os.mkfifo(path)


def _socket(path: Path) -> None:
    import socket

    with socket.socket(socket.AF_UNIX) as bound:
        bound.bind(str(path))


def _folders(path: Path) -> None:
    (path / "deeper").mkdir(parents=True)


@pytest.mark.parametrize("make", [_fifo, _socket, _folders])
def test_an_old_output_holding_anything_else_is_refused_untouched(tmp_path, capsys, make):
    """A FIFO, a socket or a folder of the user's in an old output: all deleted before."""
    out = tmp_path / "o"
    assert main(["run", "lines_and_arcs", "--out", str(out), "--no-plots"]) == 0
    before = sorted(p.name for p in out.iterdir())
    make(out / "mine")
    assert main(["run", "lines_and_arcs", "--out", str(out), "--no-plots"]) == 2
    assert "'mine'" in capsys.readouterr().err
    assert sorted(p.name for p in out.iterdir()) == sorted([*before, "mine"])


def test_the_working_folder_or_one_above_it_is_never_replaced(tmp_path, monkeypatch, capsys):
    out = tmp_path / "o"
    assert main(["run", "lines_and_arcs", "--out", str(out), "--no-plots"]) == 0
    monkeypatch.chdir(out)
    assert main(["run", "lines_and_arcs", "--out", ".", "--no-plots"]) == 2
    assert "working folder" in capsys.readouterr().err
    assert (out / "summary.json").exists()


@pytest.mark.parametrize("suffix", ["", "-old"])
def test_an_old_output_half_deleted_by_a_killed_run_is_cleaned_by_the_next(tmp_path, suffix):
    """A run killed while deleting the old output it swapped out (its manifest goes last, so
    the leftover keeps it); the two-rename fallback's ``-old`` name was never cleaned."""
    out = tmp_path / "o"
    assert main(["run", "lines_and_arcs", "--out", str(out), "--no-plots"]) == 0
    dead = subprocess.Popen([sys.executable, "-c", "pass"])
    dead.wait()
    left = tmp_path / f".o.formation-staging-{dead.pid}-abcd1234{suffix}"
    left.mkdir()
    listed = ["summary.json", "trajectory.npz"]  # summary.json already deleted
    (left / "trajectory.npz").write_bytes(b"half")
    records = {"trajectory.npz": record(left / "trajectory.npz")}
    manifest = {"command": "run", "files": listed, "records": records}
    (left / MANIFEST).write_text(json.dumps(manifest))
    assert main(["run", "lines_and_arcs", "--out", str(out), "--no-plots"]) == 0
    assert sorted(p.name for p in tmp_path.iterdir()) == ["o"]


def test_a_file_written_into_the_old_output_during_the_swap_is_kept(tmp_path, monkeypatch):
    """The check-then-swap race: a file written just after the last check was deleted with the
    old output (2 of 45 trials). It now moves into the new output, where its name is free."""
    out = tmp_path / "o"
    assert main(["run", "lines_and_arcs", "--out", str(out), "--no-plots"]) == 0
    swap = folders.swap_in

    def late_write(staging, target):
        (target / "precious.txt").write_text("mine")  # after the check, before the swap
        return swap(staging, target)

    monkeypatch.setattr(folders, "swap_in", late_write)
    assert main(["run", "lines_and_arcs", "--out", str(out), "--no-plots"]) == 0
    assert (out / "precious.txt").read_text() == "mine"
    assert sorted(p.name for p in tmp_path.iterdir()) == ["o"]


def test_another_scenarios_results_need_force(tmp_path, capsys):
    """`formation run lines_and_arcs --out runs/obstacle_optimal` replaced the other
    scenario's figures and plan.npz without a word."""
    scenario = write_scenario(tmp_path, SMALL_SCENARIO)
    out = tmp_path / "out"
    assert main(["run", str(scenario), "--out", str(out), "--no-plots"]) == 0
    before = {p.name: p.read_bytes() for p in out.iterdir()}
    assert main(["run", "lines_and_arcs", "--out", str(out), "--no-plots"]) == 2
    error = one_line_error(capsys)
    assert "'small'" in error and "--force" in error
    assert {p.name: p.read_bytes() for p in out.iterdir()} == before
    assert main(["run", "lines_and_arcs", "--out", str(out), "--no-plots", "--force"]) == 0
    assert strict_json(out / "summary.json")["scenario"] == "lines_and_arcs"
    assert main(["run", "lines_and_arcs", "--out", str(out), "--no-plots"]) == 0  # a rerun


def test_a_printed_path_is_one_line(tmp_path, capsys):
    """`--out $'runs/a\\nb'` split the summary line in two."""
    out = tmp_path / "a\nb\x1b[2J"
    assert main(["run", "lines_and_arcs", "--out", str(out), "--no-plots"]) == 0
    said = capsys.readouterr().out
    summary, filtered = said.strip().splitlines()  # the run's line, then the filter's
    assert "\x1b" not in said and filtered.startswith("safety filter:")
    assert repr(str(out)) in summary
    assert (out / "summary.json").exists()


@pytest.mark.parametrize("what", ["a FIFO", "/dev/zero", "/dev/stdin"])
def test_a_scenario_file_that_is_not_a_regular_file_is_refused_at_once(tmp_path, what):
    """A FIFO, /dev/zero or /dev/stdin said "no such file" (and a FIFO must never block)."""
    path = tmp_path / "fifo.toml"
    if what == "a FIFO":
        os.mkfifo(path)
    else:
        path = Path(what)
    done = subprocess.run(
        [sys.executable, "-m", "formation", "run", str(path), "--out", str(tmp_path / "o")],
        stdin=subprocess.PIPE,  # a pipe never written to: reading it would block
        capture_output=True,
        text=True,
        timeout=60,
        check=False,
    )
    assert done.returncode == 2
    err = done.stderr.strip().splitlines()
    assert len(err) == 1 and "not a regular file" in err[0], err
    assert not (tmp_path / "o").exists()


@pytest.mark.parametrize("exists", [True, False])
def test_a_scenario_file_named_with_a_newline_is_named_on_one_line(
    tmp_path, capsys, monkeypatch, exists
):
    monkeypatch.chdir(tmp_path)  # a short name: an error line cuts one at 60 characters
    path = Path("a\nb.toml")
    if exists:
        path.write_text("name = [")
    assert main(["run", str(path), "--out", "o"]) == 2
    err = capsys.readouterr().err
    assert len(err.strip().splitlines()) == 1 and "\\n" in err, err

"""A Ctrl-C while the command starts: from formation's first line on, exit 130 and one line,
never Python's traceback. (The interpreter's own start-up, before any of formation's code
runs, is Python's; formation keeps its share of that window small by importing nothing heavy
before it takes over SIGINT.)"""

import os
import signal
import subprocess
import sys
import time
from pathlib import Path

import pytest


def test_the_handler_is_in_place_before_anything_heavy_is_imported():
    script = (
        "import sys, signal\nimport formation.interrupts as i\nh = i.install()\n"
        "print('typing' in sys.modules, 'numpy' in sys.modules, 'casadi' in sys.modules)"
    )
    done = subprocess.run([sys.executable, "-c", script], capture_output=True, text=True)
    assert done.stdout.split() == ["False", "False", "False"], done.stderr


def _importing_casadi(pid: int) -> bool:
    """Whether process ``pid`` has begun loading CasADi's library: formation imports it only
    after its handler is in place, so from then on a Ctrl-C is formation's to handle."""
    try:
        return "libcasadi" in Path(f"/proc/{pid}/maps").read_text()
    except OSError:
        return False


@pytest.mark.skipif(not Path("/proc/self/maps").exists(), reason="needs /proc")
@pytest.mark.parametrize("delay", [0.0, 0.1, 0.3])
def test_a_ctrl_c_during_start_up_exits_130_in_one_line(tmp_path, delay):
    """In the heavy imports (CasADi, NumPy, Matplotlib) that follow the handler, not at a
    fixed time: under load, 0.15 s after the spawn was still the interpreter's own start."""
    run = subprocess.Popen(
        [sys.executable, "-m", "formation", "run", "corridor", "--out", "o", "--no-plots"],
        cwd=tmp_path,
        stdout=subprocess.PIPE,
        stderr=subprocess.PIPE,
        text=True,
    )
    while not _importing_casadi(run.pid) and run.poll() is None:
        time.sleep(0.002)
    time.sleep(delay)
    run.send_signal(signal.SIGINT)
    _, err = run.communicate(timeout=120)
    assert run.returncode == 130, err
    assert "Traceback" not in err, err
    assert err.strip().splitlines()[-1].startswith("formation: interrupted"), err


def test_an_interrupt_during_a_progress_bar_ends_its_line(capsys):
    from formation.scenarios.cli import command as cli

    with pytest.raises(KeyboardInterrupt), cli._bar("sweeping") as show:
        show(3, 10)
        raise KeyboardInterrupt
    err = capsys.readouterr().err
    assert err.endswith("3/10\n")
    with cli._bar("sweeping") as show:
        show(10, 10)
    assert capsys.readouterr().err.endswith("10/10\n")  # no second newline when it finished


HEAVY = ("networkx", "matplotlib", "distributed", "dask")


@pytest.mark.parametrize(
    "argv",
    [
        ["run", "lines_and_arcs", "--no-plots", "--out", "o"],
        ["sweep", "lines_and_arcs", "--set", "sensing.noise_l=0,0.01", "--no-plots", "--out", "s"],
    ],
    ids=["run", "sweep"],
)
def test_a_command_without_figures_imports_no_plotting_graph_or_cluster_library(tmp_path, argv):
    """networkx took a fifth of a second of CPU on every run, matplotlib more on every sweep
    (its report module imported it for the figure), for nothing."""
    script = (
        "import sys\nfrom formation.scenarios.cli import main\ncode = main(sys.argv[1:])\n"
        f"print(code, *sorted(m for m in {HEAVY!r} if m in sys.modules))"
    )
    done = subprocess.run(
        [sys.executable, "-c", script, *argv], cwd=tmp_path, capture_output=True, text=True
    )
    assert done.stdout.split()[-1:] == ["0"], done.stdout + done.stderr


@pytest.mark.parametrize(
    "module, absent",
    [
        ("formation.planner.problem", "formation.planner.solve"),
        ("formation.scenarios.spec.load", "formation.scenarios.jobs.pipeline"),
    ],
)
def test_a_package_imports_its_names_when_first_used(module, absent):
    """Importing one module of formation.planner or .scenarios imported the whole package
    (its __init__ imported every name it offers). (formation.control's stay imported with it:
    its ``rollout`` is a function and a module.)"""
    script = (
        f"import sys, {module}\nprint({absent!r} in sys.modules)\n"
        "from formation.control import Simulator\nfrom formation.planner import Planner\n"
        "from formation.scenarios import run\n"
        "print(Simulator.__name__, Planner.__name__, run.__name__)"
    )
    done = subprocess.run([sys.executable, "-c", script], capture_output=True, text=True)
    assert done.stdout.split() == ["False", "Simulator", "Planner", "run"], done.stderr


def test_the_parser_reads_the_version_only_for_version(monkeypatch, capsys):
    """Every command looked its version up in the package's metadata (0.1 s of its start-up)
    to build the parser; now only ``--version`` does."""
    import formation
    from formation.scenarios.cli.arguments import parser

    def looked_up() -> str:
        raise AssertionError("the version was looked up")

    monkeypatch.setattr(formation, "_version", looked_up)
    assert parser().parse_args(["scenarios"]).command == "scenarios"
    monkeypatch.undo()
    with pytest.raises(SystemExit) as done:
        parser().parse_args(["--version"])
    assert done.value.code == 0
    assert capsys.readouterr().out == f"formation {formation.__version__}\n"


SOLVING = tuple(
    f"formation.planner.{m}"
    for m in (
        "builds",
        "compiled",
        "transcription",
        "stage",
        "solve",
        "solvers",
        "receding",
        "passing",
        "footprint",
        "braking",
    )
)


SWEEP = ["sweep", "lines_and_arcs", "--set", "sensing.noise_l=0,0.01", "--no-plots", "--out", "s"]


@pytest.mark.parametrize(
    "argv, imported",
    [
        (["run", "lines_and_arcs", "--no-plots", "--out", "o"], False),
        (SWEEP, False),
        (["run", "corridor", "--no-plots", "--out", "o"], True),
    ],
    ids=["given", "sweep", "planned"],
)
def test_only_a_planned_leader_imports_the_planners_solving_modules(tmp_path, argv, imported):
    """A run or sweep of a given motion imported the planner's NLP builders and receding
    horizon (through the pipeline's, the summary's, the scenario's and the sweep runner's
    imports): 25-40 ms of every start-up for nothing."""
    script = (
        "import sys\nfrom formation.scenarios.cli import main\ncode = main(sys.argv[1:])\n"
        f"print(code, *sorted(m for m in {SOLVING!r} if m in sys.modules))"
    )
    done = subprocess.run(
        [sys.executable, "-c", script, *argv], cwd=tmp_path, capture_output=True, text=True
    )
    code, *loaded = done.stdout.split("\n")[-2].split()
    assert code == "0", done.stdout + done.stderr
    assert ("formation.planner.solve" in loaded) if imported else not loaded, loaded


@pytest.mark.parametrize("own", [None, "28"])
def test_numpys_openblas_threads_sleep_when_idle_and_casadis_are_left_alone(own):
    """NumPy's OpenBLAS threads spun 2**28 cycles each after the import, 0.06 s of CPU on
    every command. NumPy is imported with OPENBLAS_THREAD_TIMEOUT set, and the variable is
    back as it was for the command (CasADi's OpenBLAS, loaded later by Ipopt, reads it then);
    a user's own value stands."""
    script = (
        "import os, sys, types\n"
        "seen = []\n"
        "class Spy:\n"
        "    def find_spec(self, name, path=None, target=None):\n"
        "        if name == 'numpy':\n"
        "            seen.append(os.environ.get('OPENBLAS_THREAD_TIMEOUT'))\n"
        "sys.meta_path.insert(0, Spy())\n"
        "def main():\n"
        "    print(*seen, os.environ.get('OPENBLAS_THREAD_TIMEOUT'))\n"
        "    return 0\n"
        "sys.modules['formation.scenarios.cli'] = types.SimpleNamespace(main=main)\n"
        "import formation.__main__ as command\n"
        "command.entry()"
    )
    env = {k: v for k, v in os.environ.items() if k != "OPENBLAS_THREAD_TIMEOUT"}
    if own is not None:
        env["OPENBLAS_THREAD_TIMEOUT"] = own
    done = subprocess.run([sys.executable, "-c", script], env=env, capture_output=True, text=True)
    assert done.returncode == 0, done.stderr
    assert done.stdout.split() == (["4", "None"] if own is None else [own, own])


UNUSED_BY_A_RUN = (
    "formation.control.engine.embed",
    "formation.control.engine.replay",
    "formation.scenarios.jobs.replay",
    "formation.control.laws.tracking",
)


def test_a_run_of_a_given_motion_imports_neither_codegen_nor_the_leaders_tracking(tmp_path):
    """The command imported the C generator and replay writer of ``formation codegen``, and the
    pipeline a planned leader's tracking controller, for every run."""
    script = (
        "import sys\nfrom formation.scenarios.cli import main\n"
        "code = main(['run', 'lines_and_arcs', '--no-plots', '--out', 'o'])\n"
        f"print(code, *sorted(m for m in {UNUSED_BY_A_RUN!r} if m in sys.modules))"
    )
    done = subprocess.run(
        [sys.executable, "-c", script], cwd=tmp_path, capture_output=True, text=True
    )
    assert done.stdout.split("\n")[-2].split() == ["0"], done.stdout + done.stderr

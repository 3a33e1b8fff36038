"""The ``formation sweep`` command: its CSV, figure and table, validation before anything runs,
Ctrl-C and a killed resource tracker."""

import csv
import math
import os
import subprocess
import sys
from dataclasses import replace
from pathlib import Path

import pytest

from formation.scenarios.cli import main

# Local Dask clusters, and the sanitizer build of tests/test_boundary.py, spawn processes of
# their own: in one test process, one after another, they never crowd the machine together.
pytestmark = pytest.mark.xdist_group("processes")


def test_sweep_command_writes_csv_and_figure(tmp_path, capsys):
    out = tmp_path / "sweep"
    code = main(
        ["sweep", "lines_and_arcs", "--set", "sensing.noise_psi=0,0.02", "--seeds", "2",
         "--workers", "2", "--out", str(out)]
    )  # fmt: skip
    assert code == 0
    rows = list(csv.DictReader((out / "sweep.csv").open()))
    assert [(r["sensing.noise_psi"], r["seed"]) for r in rows] == [
        ("0", "0"), ("0", "1"), ("0.02", "0"), ("0.02", "1")
    ]  # fmt: skip
    assert all(r["status"] == "ok" and math.isfinite(float(r["final_shape_error"])) for r in rows)
    assert (out / "sweep.png").stat().st_size > 10_000
    captured = capsys.readouterr()
    assert "sensing.noise_psi=0.02" in captured.out
    # Into a log (not a terminal), whole lines of progress: no carriage return between them.
    progress = [line for line in captured.err.splitlines() if "sweeping" in line]
    assert "\r" not in captured.err and progress[-1].endswith("4/4")


@pytest.mark.parametrize(
    ("args", "words"),
    [
        (["--set", "sensing.noise_l=-1"], "sensing.noise_l: must not be negative"),
        (["--set", "robot.d=0.1,0"], "robot.d: must be positive"),
        (["--set", "followers[9].l=1"], "no item [9]"),
        (["--set", "sensing.noise_l"], "expected KEY=V1,V2"),
        (["--seeds", "0"], "--seeds: must lie in [1, 10000]"),
        (["--set", "robot.d=0.1", "--set", "robot.d=0.2"], "robot.d: is given twice"),
    ],
)
def test_bad_sweeps_exit_2_before_running(tmp_path, capsys, args, words):
    out = tmp_path / "o"
    assert main(["sweep", "lines_and_arcs", *args, "--out", str(out)]) == 2
    err = capsys.readouterr().err.strip().splitlines()
    assert len(err) == 1 and words in err[0], err
    assert not out.exists()


@pytest.mark.parametrize("name", ['"A\\nB\\u001b[31m"', '"' + "x" * 100_000 + '"'])
def test_an_error_line_repeats_a_bad_value_escaped_and_bounded(tmp_path, capsys, name):
    """A newline and an escape sequence printed raw before, and a 1 MB name in full."""
    out = tmp_path / "s"
    assert main(["sweep", "lines_and_arcs", "--set", f"leader.name={name}", "--out", str(out)]) == 2
    err = capsys.readouterr().err
    assert len(err.strip().splitlines()) == 1 and "\x1b" not in err
    assert len(err) < 400 and not out.exists()


def test_a_sweep_whose_every_variant_fails_still_writes_its_rows(tmp_path):
    """Every rollout without a plan: the figure's log scale had no value (an exit 1, no CSV)."""
    out = tmp_path / "s"
    args = ["sweep", "obstacle_optimal", "--set", "planner.margin=5.0,6.0", "--workers", "1"]
    assert main([*args, "--out", str(out)]) == 0
    rows = list(csv.DictReader((out / "sweep.csv").open()))
    assert [r["status"] for r in rows] == ["no plan", "no plan"]
    assert (out / "sweep.png").stat().st_size > 5_000
    # No number exists for a failed run: an empty cell (it was "nan"), the reason beside it.
    assert all(r["final_shape_error"] == "" and r["error"] for r in rows)
    assert "nan" not in (out / "sweep.csv").read_text().lower()


def test_a_ctrl_c_to_the_whole_group_stops_a_sweep_in_one_line(tmp_path):
    """A terminal's Ctrl-C reaches every process of the group: each Dask worker printed its
    KeyboardInterrupt or CancelledError traceback. Now the workers ignore it and the command
    shuts them down: exit 130, one line. (It was a known race under load, the sweep's process
    ignoring a Ctrl-C that came as it forked a worker: test_sweep_workers.py's
    test_a_ctrl_c_while_a_worker_is_forked_is_not_lost.)"""
    import os
    import signal
    import subprocess
    import sys

    command = [sys.executable, "-m", "formation", "sweep", "lines_and_arcs", "--set"]
    # 240 variants (~9 s): forked workers finish 4 before the interrupt lands.
    command += ["duration=11.0,12.0,13.0,14.0", "--seeds", "60", "--workers", "2"]
    command += ["--out", "s", "--no-plots"]
    run = subprocess.Popen(
        command,
        cwd=tmp_path,
        stderr=subprocess.PIPE,
        stdout=subprocess.PIPE,
        text=True,
        start_new_session=True,
    )
    assert run.stderr is not None
    first = ""
    while "0/240" not in first and run.poll() is None:  # the bar's first draw: workers are up
        first += run.stderr.read(1)
    os.killpg(run.pid, signal.SIGINT)
    _, rest = run.communicate(timeout=120)
    assert run.returncode == 130, first + rest
    assert "Traceback" not in rest and "Error" not in rest, rest
    assert rest.strip().splitlines()[-1].startswith("formation: interrupted")


def test_after_an_interrupt_a_half_built_objects_finaliser_prints_nothing(capsys):
    """A Ctrl-C that cut a dask Future's __init__ short made its __del__ raise
    AttributeError, which Python printed as a traceback after "interrupted" (seen once, under
    load, in the test above). Before an interrupt such errors are still reported."""
    import signal
    import sys

    from formation import interrupts

    saved = (signal.getsignal(signal.SIGINT), signal.getsignal(signal.SIGTERM), sys.unraisablehook)
    try:
        sys.unraisablehook = sys.__unraisablehook__  # Python's own report, not pytest's
        handler = interrupts.install()

        class HalfBuilt:
            def __del__(self) -> None:
                raise AttributeError("'Future' object has no attribute '_client'")

        HalfBuilt()
        assert "no attribute '_client'" in capsys.readouterr().err
        handler.seen = True
        HalfBuilt()
        assert capsys.readouterr().err == ""
    finally:
        signal.signal(signal.SIGINT, saved[0])
        signal.signal(signal.SIGTERM, saved[1])
        sys.unraisablehook = saved[2]


def _descendants(pid: int) -> list[int]:
    found, waiting = [], [pid]
    while waiting:
        parent = waiting.pop()
        try:
            tasks = Path(f"/proc/{parent}/task").iterdir()
            children = [int(c) for t in tasks for c in (t / "children").read_text().split()]
        except OSError:
            continue
        found += children
        waiting += children
    return found


def _is_resource_tracker(pid: int) -> bool:
    try:
        return b"resource_tracker" in Path(f"/proc/{pid}/cmdline").read_bytes()
    except OSError:
        return False


@pytest.mark.skipif(not Path("/proc/self/task").exists(), reason="needs /proc")
def test_a_killed_resource_tracker_leaves_a_sweep_clean(tmp_path):
    """SIGKILL to multiprocessing's resource tracker (a local Dask cluster's): exit 0 and
    right rows, but 12 tracebacks. Every tracker seen while the sweep runs is killed."""
    import signal
    import subprocess
    import sys
    import time

    command = [sys.executable, "-m", "formation", "sweep", "lines_and_arcs", "--set"]
    command += ["sensing.noise_l=0,0.01", "--seeds", "2", "--workers", "2", "--no-plots"]
    run = subprocess.Popen(
        [*command, "--out", "s"], cwd=tmp_path, stdout=subprocess.PIPE, stderr=subprocess.PIPE
    )
    killed = set()
    while run.poll() is None:
        for pid in _descendants(run.pid):
            if pid not in killed and _is_resource_tracker(pid):
                os.kill(pid, signal.SIGKILL)
                killed.add(pid)
        time.sleep(0.01)
    _, err = run.communicate(timeout=120)
    assert run.returncode == 0, err.decode()
    assert b"Traceback" not in err, err.decode()
    rows = list(csv.DictReader((tmp_path / "s" / "sweep.csv").open()))
    assert [r["status"] for r in rows] == ["ok"] * 4
    assert rows[2]["final_shape_error"] != rows[3]["final_shape_error"]  # each seed its own


def test_a_setting_without_a_finished_run_shows_no_gap():
    from formation.scenarios.sweep.report import SettingRow

    failed = SettingRow("a", 1, 1, math.nan, math.nan, math.nan, 0)
    assert failed.gap_text == "—"
    assert replace(failed, min_gap_m=0.1234).gap_text == "0.123 m"


def test_the_table_by_setting_takes_numpys_median_without_importing_numpy_ma():
    """The table's median was NumPy's, whose first call imports numpy.ma: 16 ms of CPU that
    nothing else in a sweep's process spends; then the statistics module's, whose import
    spends 15 ms. Its median is still NumPy's, to the bit, of an odd and an even count."""
    code = (
        "import sys\n"
        "import numpy as np\n"
        "from formation.scenarios.spec.load import parse_toml, read_scenario_text\n"
        "from formation.scenarios.sweep import Outcome, Status, by_setting, parse_axis\n"
        "from formation.scenarios.sweep.variants import plan_sweep\n"
        "text, source = read_scenario_text('lines_and_arcs')\n"
        "axis = parse_axis('followers[0].l=0.8,1.0')\n"
        "rng = np.random.default_rng(3)\n"
        "tables = []\n"
        "for seeds in (4, 3):\n"
        "    sweep = plan_sweep(parse_toml(text, source), source, [axis], seeds)\n"
        "    errors = rng.standard_normal(2 * seeds) * 1e-3\n"
        "    outcomes = [Outcome(Status.OK, None, e, 0.5, 0.5, 0, 0, 0.0, 1.0, 0.1)\n"
        "        for e in errors]\n"
        "    tables.append((seeds, errors, by_setting(sweep, outcomes)))\n"
        "print('numpy.ma' in sys.modules, 'statistics' in sys.modules)\n"
        "for seeds, errors, rows in tables:\n"
        "    assert [r.median_error for r in rows] == [float(np.median(errors[:seeds])),\n"
        "        float(np.median(errors[seeds:]))]\n"
    )
    found = subprocess.run([sys.executable, "-c", code], capture_output=True, text=True)
    assert found.returncode == 0, found.stderr
    assert found.stdout.strip() == "False False"


def test_the_table_by_setting_takes_numpys_largest_error_and_smallest_gap():
    """The table's largest error and smallest gap, now of Python floats, are NumPy's max and
    nanmin of them: a gap a run has none of (NaN) is left out, a setting with none is NaN."""
    import numpy as np

    from formation.scenarios.spec.load import parse_toml, read_scenario_text
    from formation.scenarios.sweep import Outcome, Status, by_setting, parse_axis
    from formation.scenarios.sweep.variants import plan_sweep

    text, source = read_scenario_text("lines_and_arcs")
    axis = parse_axis("followers[0].l=0.8,1.0")
    sweep = plan_sweep(parse_toml(text, source), source, [axis], 3)
    rng = np.random.default_rng(5)
    errors = rng.standard_normal(6) ** 2
    gaps = np.array([0.3, math.nan, -0.01, math.nan, math.nan, math.nan])
    outcomes = [
        Outcome(Status.OK, None, e, g, math.nan, 0, 0, 0.0, 1.0, 0.1)
        for e, g in zip(errors, gaps, strict=True)
    ]
    first, second = by_setting(sweep, outcomes)
    assert first.max_error == float(np.max(errors[:3]))
    assert second.max_error == float(np.max(errors[3:]))
    assert first.min_gap_m == float(np.nanmin(gaps[:3])) == -0.01
    assert math.isnan(second.min_gap_m)

"""Sweeps: the --set grammar, validation before anything runs, a local Dask cluster giving the
same results as the rollouts one by one, and a worker lost mid-sweep losing nothing."""

import csv
import functools
import math
import os
import struct
import subprocess
import sys
from dataclasses import astuple, replace
from pathlib import Path

import numpy as np
import pytest

from formation.scenarios.cli import main
from formation.scenarios.spec.errors import ScenarioError
from formation.scenarios.spec.load import parse_toml, read_scenario_text
from formation.scenarios.sweep import (
    Axis,
    Status,
    apply,
    execute,
    parse_axis,
    plan_sweep,
    run_variant,
)

# Local Dask clusters, and the sanitizer build of tests/test_boundary.py, spawn processes of
# their own: in one test process, one after another, they never crowd the machine together.
pytestmark = pytest.mark.xdist_group("processes")
TESTS = Path(__file__).parent


def test_set_values_are_toml():
    assert parse_axis("sensing.noise_l=0,0.01, 5e-2") == Axis("sensing.noise_l", (0, 0.01, 0.05))
    axis = parse_axis("followers[1].gains=[1.0, 2.0],[3, 4]")
    assert axis.values == ([1.0, 2.0], [3, 4])
    assert parse_axis('name="a,b","c"').values == ("a,b", "c")
    for bad in ("sensing.noise_l", "=1", "x=1,,2", "x=[1"):
        with pytest.raises(ScenarioError):
            parse_axis(bad)


def test_apply_sets_nested_keys_and_refuses_missing_items():
    data = {"followers": [{"l": 1.0}, {"l": 2.0}], "robot": {"d": 0.1}}
    apply(data, "followers[1].l", 3.0)
    apply(data, "sensing.delay", 2)
    assert data["followers"][1]["l"] == 3.0 and data["sensing"] == {"delay": 2}
    with pytest.raises(ScenarioError, match="no item"):
        apply(data, "followers[5].l", 1.0)
    with pytest.raises(ScenarioError, match="no array"):
        apply(data, "obstacles[0].radius", 1.0)


def _sweep(seeds: int = 2):
    text, source = read_scenario_text("lines_and_arcs")
    data = parse_toml(text, source)
    data["duration"] = 4.0
    axes = [parse_axis("sensing.noise_l=0,0.02"), parse_axis("sensing.delay=2")]
    return plan_sweep(data, source, axes, seeds)


def _same(one, two):
    # Equal but for the wall time; NaN (no obstacle) equals NaN.
    np.testing.assert_equal(
        [astuple(replace(o, wall_time_s=0.0)) for o in one],
        [astuple(replace(o, wall_time_s=0.0)) for o in two],
    )


def test_a_local_cluster_sweep_equals_the_rollouts_one_by_one():
    sweep = _sweep()
    assert len(sweep.variants) == 4
    seen = []
    outcomes = execute(sweep, workers=2, progress=lambda done, total: seen.append((done, total)))
    assert seen[-1] == (4, 4)
    alone = [run_variant(sweep.base, sweep.source, sweep.axes, v) for v in sweep.variants]
    _same(outcomes, alone)
    assert all(o.status is Status.OK and o.error is None for o in outcomes)
    # Noise changes the outcome, and each seed its own.
    errors = [o.final_shape_error for o in outcomes]
    assert errors[0] == errors[1]  # no noise: the seed does not matter
    assert errors[2] != errors[3]


def test_a_worker_lost_mid_sweep_loses_no_results(tmp_path, monkeypatch):
    monkeypatch.setenv(
        "PYTHONPATH", os.pathsep.join([str(TESTS), os.environ.get("PYTHONPATH", "")])
    )
    from sweep_chaos import crash_once

    sweep = _sweep(seeds=1)
    task = functools.partial(crash_once, str(tmp_path / "crashed"))
    outcomes = execute(sweep, workers=2, task=task)
    assert (tmp_path / "crashed").exists()  # a worker did die
    alone = [run_variant(sweep.base, sweep.source, sweep.axes, v) for v in sweep.variants]
    _same(outcomes, alone)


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


def test_without_dask_a_sweep_runs_on_local_processes(monkeypatch):
    import sys

    monkeypatch.setitem(sys.modules, "distributed", None)  # import distributed -> ImportError
    sweep = _sweep(seeds=1)
    outcomes = execute(sweep, workers=2)
    alone = [run_variant(sweep.base, sweep.source, sweep.axes, v) for v in sweep.variants]
    _same(outcomes, alone)
    with pytest.raises(ScenarioError, match="needs dask"):
        execute(sweep, scheduler="tcp://127.0.0.1:1")


def test_a_dotted_index_into_an_array_of_tables_says_how_to_write_it():
    from formation.scenarios.spec.errors import ScenarioError
    from formation.scenarios.sweep.grammar import apply

    data = {"followers": [{"name": "R2", "l": 1.0}]}
    with pytest.raises(ScenarioError, match=r"write name\[i\]"):
        apply(data, "followers.0.l", 0.8)
    apply(data, "followers[0].l", 0.8)
    assert data["followers"][0]["l"] == 0.8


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


def test_an_inline_table_is_one_value():
    """Its commas were taken for the values' (a TOML error before)."""
    axis = parse_axis("robot={d=0.1,radius=0.15},{d=0.2,radius=0.15}")
    assert axis.values == ({"d": 0.1, "radius": 0.15}, {"d": 0.2, "radius": 0.15})


@pytest.mark.timeout(60)  # the hang it was fails here
@pytest.mark.parametrize(
    "answer",
    [
        b"",
        bytes(range(256)) * 64,
        # 16 bytes of frames, the first announced at 2^62 bytes: a struct.error, exit 1 before
        struct.pack("<QQQ", 16, 2**62, 0),
    ],
    ids=["silent", "garbage", "huge frame"],
)
def test_a_scheduler_that_never_answers_or_answers_garbage_is_refused(tmp_path, capsys, answer):
    """A listener that accepts and says nothing hung the sweep for ever; one that sends random
    bytes was "out of memory". Both: exit 2, "cannot reach", within the timeout."""
    import socket
    import threading

    listener = socket.socket()
    listener.bind(("127.0.0.1", 0))
    listener.listen(8)
    port = listener.getsockname()[1]
    accepted = []

    def serve() -> None:
        while True:
            try:
                connection, _ = listener.accept()
            except OSError:
                return
            accepted.append(connection)
            if answer:
                connection.sendall(answer)

    threading.Thread(target=serve, daemon=True).start()
    args = ["sweep", "lines_and_arcs", "--set", "robot.d=0.2", "--out", str(tmp_path / "s")]
    try:
        assert main([*args, "--scheduler", f"tcp://127.0.0.1:{port}"]) == 2
    finally:
        listener.close()
    last = capsys.readouterr().err.strip().splitlines()[-1]
    assert last.startswith("formation: error: --scheduler: cannot reach")


def test_a_variant_that_kills_every_worker_it_runs_on_is_a_failed_row(tmp_path, monkeypatch):
    """Dask gives up on it (KilledWorker): the sweep ended with exit 1 and no CSV before."""
    import dask

    monkeypatch.setenv(
        "PYTHONPATH", os.pathsep.join([str(TESTS), os.environ.get("PYTHONPATH", "")])
    )
    from sweep_chaos import crash_always

    sweep = _sweep(seeds=1)
    task = functools.partial(crash_always, str(tmp_path / "crashes"))
    with dask.config.set({"distributed.scheduler.allowed-failures": 1}):
        outcomes = execute(sweep, workers=2, task=task, batch=1)
    assert [o.status for o in outcomes] == [Status.OK, Status.FAILED]
    assert "worker died" in (outcomes[1].error or "")
    assert len((tmp_path / "crashes").read_text()) >= 1


@pytest.mark.xfail(
    strict=False,
    reason="known race, open: under the full suite's load the group's SIGINT sometimes lands "
    "while the forked workers start, and the sweep does not exit 130 (alone it always does)",
)
def test_a_ctrl_c_to_the_whole_group_stops_a_sweep_in_one_line(tmp_path):
    """A terminal's Ctrl-C reaches every process of the group: each Dask worker printed its
    KeyboardInterrupt or CancelledError traceback. Now the workers ignore it and the command
    shuts them down: exit 130, one line."""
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


def test_a_variant_beyond_its_workers_share_of_memory_is_a_failed_row(monkeypatch):
    """Each worker of a local cluster gets total/N memory, but the estimate checked the
    whole machine's: the variant killed its worker. It is now refused in the worker, a row."""
    from formation.scenarios.spec.load import parse_toml, read_scenario_text
    from formation.scenarios.sweep import runner
    from formation.scenarios.sweep.grammar import parse_axis
    from formation.scenarios.sweep.variants import plan_sweep

    assert runner.worker_memory() is None  # not in a Dask worker
    text, source = read_scenario_text("lines_and_arcs")
    sweep = plan_sweep(parse_toml(text, source), source, [parse_axis("duration=5.0")], 1)
    monkeypatch.setattr(runner, "worker_memory", lambda: 1 << 20)
    (outcome,) = runner.run_variants(
        runner.run_variant, sweep.base, source, sweep.axes, sweep.variants
    )
    assert outcome.status is runner.Status.FAILED
    assert "a worker has 0.0 GiB (fewer --workers give each more)" in (outcome.error or "")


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


def test_a_batch_equals_its_variants_run_separately():
    """Bit for bit: one batch of every variant in one worker, each variant a batch of its own
    on its own fresh worker, and each variant in this process."""
    sweep = _sweep()
    together = execute(sweep, workers=1, batch=len(sweep.variants))
    apart = execute(sweep, workers=len(sweep.variants), batch=1)
    alone = [run_variant(sweep.base, sweep.source, sweep.axes, v) for v in sweep.variants]
    _same(together, alone)
    _same(apart, alone)


def test_workers_start_with_the_engine_loaded(monkeypatch):
    from sweep_chaos import engine_loaded_before

    monkeypatch.syspath_prepend(str(TESTS))
    sweep = _sweep(seeds=1)
    outcomes = execute(sweep, workers=2, task=engine_loaded_before, batch=1)
    assert [o.error for o in outcomes] == ["True True True"] * len(sweep.variants)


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


def test_workers_run_the_scenarios_the_sweep_parsed(monkeypatch):
    """Each setting is parsed once, when the sweep is planned: the workers (forked after it)
    parse nothing, and a seed's variant equals its own parse."""
    from formation.scenarios.sweep import runner, variants

    sweep = _sweep()
    assert len(sweep.scenarios) == len(sweep.variants) // 2
    for i, variant in enumerate(sweep.variants):
        data = variants.variant_data(sweep.base, sweep.axes, variant)
        assert variants.variant_scenario(sweep, i) == variants.parse_scenario(data, sweep.source)

    def refuse(*args: object) -> None:
        raise AssertionError("a variant was parsed again")

    monkeypatch.setattr(runner, "parse_scenario", refuse)
    monkeypatch.setattr(variants, "parse_scenario", refuse)
    outcomes = execute(sweep, workers=2)
    assert [o.status for o in outcomes] == [Status.OK] * len(sweep.variants), outcomes[0].error


def test_a_batch_plans_each_leader_problem_once_and_equals_its_separate_runs(monkeypatch):
    """Two follower gains of a planned scenario: one plan for both, and the same outcomes, bit
    for bit, as each variant run alone (planning its own)."""
    from formation.scenarios.jobs import pipeline
    from formation.scenarios.sweep import runner

    text, source = read_scenario_text("obstacle_optimal")
    axes = [parse_axis("followers[0].gains=[1.0, 2.0],[2.0, 2.0]")]
    sweep = plan_sweep(parse_toml(text, source), source, axes, 1)
    alone = [run_variant(sweep.base, sweep.source, sweep.axes, v) for v in sweep.variants]
    planned = []

    def counted(scenario, **kwargs):
        planned.append(scenario.planning)
        return pipeline.plan_leader(scenario, **kwargs)

    monkeypatch.setattr(runner, "plan_leader", counted)
    together = runner.run_parsed(sweep, 0, len(sweep.variants))
    assert len(planned) == 1
    _same(together, alone)
    assert all(o.status is Status.OK for o in together)
    assert together[0].final_shape_error != together[1].final_shape_error


def test_a_sweep_on_a_schedulers_cluster_equals_the_local_one():
    """The parsed scenarios travel to the cluster's workers, which start with nothing."""
    import logging

    from distributed import LocalCluster

    sweep = _sweep()
    local = execute(sweep, workers=2)
    with LocalCluster(
        n_workers=1,
        threads_per_worker=1,
        processes=True,
        dashboard_address=None,
        silence_logs=logging.CRITICAL,
    ) as cluster:
        remote = execute(sweep, scheduler=cluster.scheduler_address, batch=3)
    _same(remote, local)


def test_the_pool_gives_up_a_batch_that_kills_every_worker_and_reports_one_that_raises(
    monkeypatch,
):
    from sweep_chaos import probe

    from formation.scenarios.sweep import pool

    monkeypatch.syspath_prepend(str(TESTS))
    results: dict[int, object] = {}
    batches = [(0,), (1,), (2,), (3,)]
    pool.run_batches(probe, batches, 2, results.__setitem__, allowed_failures=2)
    assert results == {0: 0, 1: pool.Died(3), 2: pool.Raised("ValueError: two"), 3: 30}


@pytest.mark.parametrize(
    ("name", "sets", "seeds", "structures"),
    [
        # Shapes and seeds share a structure; each noise is one of its own.
        ("lines_and_arcs", ["followers[0].l=0.8,1.2", "sensing.noise_l=0,0.01"], 2, 2),
        # Switching followers hold their shape in their memory: a structure per shape.
        ("obstacle_line", ["followers[0].l=0.9,1.1", "followers[3].l=[1.0,1.0],[1.1,1.0]"], 1, 2),
    ],
)
def test_variants_of_one_structure_are_one_engine_batch_equal_to_their_runs(
    monkeypatch, name, sets, seeds, structures
):
    """The variants of a batch went through the pipeline one by one (the formation's data,
    the simulator and the lead robot's drive rebuilt for each); now one engine batch per
    structure rolls them out, and each outcome is its separate run's, bit for bit."""
    from formation.scenarios.sweep import batched, runner

    text, source = read_scenario_text(name)
    sweep = plan_sweep(parse_toml(text, source), source, [parse_axis(s) for s in sets], seeds)
    alone = [run_variant(sweep.base, sweep.source, sweep.axes, v) for v in sweep.variants]
    built = []
    simulator = batched.Simulator

    def counted(*args, **kwargs):
        built.append(args[0])
        return simulator(*args, **kwargs)

    monkeypatch.setattr(batched, "Simulator", counted)
    monkeypatch.setattr(runner, "run", lambda *a, **k: pytest.fail("a variant ran alone"))
    together = runner.run_parsed(sweep, 0, len(sweep.variants))
    assert len(built) == structures
    _same(together, alone)
    assert all(o.status is Status.OK for o in together)
    assert len({o.final_shape_error for o in together}) > 1


def test_a_batch_the_engine_fails_runs_its_variants_alone(monkeypatch):
    """Each variant of a failed batch fails, or not, on its own, as its separate run does."""
    from formation.control.engine.simulator import Simulator
    from formation.scenarios.sweep import runner

    sweep = _sweep()
    alone = [run_variant(sweep.base, sweep.source, sweep.axes, v) for v in sweep.variants]

    def broken(*args, **kwargs):
        raise RuntimeError("the compiled rollout failed (status 3)")

    monkeypatch.setattr(Simulator, "run_batch", broken)
    _same(runner.run_parsed(sweep, 0, len(sweep.variants)), alone)


def test_a_variant_whose_structure_cannot_be_compared_runs_alone(monkeypatch):
    from formation.scenarios.sweep import runner

    sweep = _sweep(seeds=1)
    alone = [run_variant(sweep.base, sweep.source, sweep.axes, v) for v in sweep.variants]

    def uncomparable(*args, **kwargs):
        raise ValueError("The truth value of an array with more than one element is ambiguous")

    monkeypatch.setattr(runner, "group_of", uncomparable)
    _same(runner.run_parsed(sweep, 0, len(sweep.variants)), alone)


@pytest.mark.parametrize(
    ("name", "axes"),
    [
        ("parallel_parking", ["robot.radius=0.15,0.16", "robot.rate=50,25"]),
        ("parallel_parking", ["robot.radius=0.15,0.16", "dt=0.01,0.005"]),
        ("planned_detour", ["robot.a_max=0.4,0.3", "robot.alpha_max=1.0"]),
    ],
    ids=["rate", "dt", "a_max"],
)
def test_a_planned_batch_over_the_tracking_settings_equals_its_separate_runs(name, axes):
    """A planned leader tracks its plan at its rate, limits and step: the batch took the first
    variant's tracked commands for every variant (rows that were not their runs'; for a dt
    axis, every row failed on commands held for another step)."""
    from formation.scenarios.sweep import runner

    text, source = read_scenario_text(name)
    axes = [parse_axis(a) for a in axes]
    sweep = plan_sweep(parse_toml(text, source), source, axes, 1)
    alone = [run_variant(sweep.base, sweep.source, sweep.axes, v) for v in sweep.variants]
    together = runner.run_parsed(sweep, 0, len(sweep.variants))
    _same(together, alone)
    assert all(o.status is Status.OK for o in together), [o.error for o in together]
    assert together[0].final_shape_error != together[1].final_shape_error


def test_a_variant_whose_driven_motion_fails_runs_alone(monkeypatch):
    """A batch's driven motion that raises fails no variant: each runs, and ends, alone."""
    from formation.scenarios.sweep import runner

    sweep = _sweep(seeds=1)
    alone = [run_variant(sweep.base, sweep.source, sweep.axes, v) for v in sweep.variants]

    def broken(*args, **kwargs):
        raise ValueError("held commands are for steps of 0.01 s, not 0.005 s")

    monkeypatch.setattr(runner, "driven", broken)
    together = runner.run_parsed(sweep, 0, len(sweep.variants))
    _same(together, alone)
    assert all(o.status is Status.OK for o in together)


def test_a_seed_is_set_in_a_copy_of_an_inline_table_value():
    """The seed went into the ``--set`` value itself, so its other rows showed it too."""
    from formation.scenarios.sweep.variants import Variant, variant_data

    text, source = read_scenario_text("lines_and_arcs")
    axis = parse_axis("sensing={noise_l=0.02}")
    data = variant_data(parse_toml(text, source), [axis], Variant(axis.values, seed=3))
    assert data["sensing"] == {"noise_l": 0.02, "seed": 3}
    assert axis.values == ({"noise_l": 0.02},)


def test_a_setting_without_a_finished_run_shows_no_gap():
    from formation.scenarios.sweep.report import SettingRow

    failed = SettingRow("a", 1, 1, math.nan, math.nan, math.nan, 0)
    assert failed.gap_text == "—"
    assert replace(failed, min_gap_m=0.1234).gap_text == "0.123 m"


def test_a_rollout_outside_any_worker_imports_no_dask():
    """Each rollout asks how much memory its worker has; outside a Dask worker (a local
    worker, the Monte-Carlo's) the question imported distributed: 0.8 s of CPU a process."""
    code = (
        "import sys\n"
        "from formation.scenarios.sweep.runner import worker_memory\n"
        "assert worker_memory() is None\n"
        "print('distributed' in sys.modules)\n"
    )
    found = subprocess.run([sys.executable, "-c", code], capture_output=True, text=True, check=True)
    assert found.stdout.strip() == "False"


def test_the_table_by_setting_takes_numpys_median_without_importing_numpy_ma():
    """The table's median was NumPy's, whose first call imports numpy.ma: 16 ms of CPU that
    nothing else in a sweep's process spends. Its median is still NumPy's, to the bit."""
    code = (
        "import sys\n"
        "import numpy as np\n"
        "from formation.scenarios.spec.load import parse_toml, read_scenario_text\n"
        "from formation.scenarios.sweep import Outcome, Status, by_setting, parse_axis\n"
        "from formation.scenarios.sweep.variants import plan_sweep\n"
        "text, source = read_scenario_text('lines_and_arcs')\n"
        "axis = parse_axis('followers[0].l=0.8,1.0')\n"
        "sweep = plan_sweep(parse_toml(text, source), source, [axis], 4)\n"
        "rng = np.random.default_rng(3)\n"
        "errors = rng.standard_normal(8) * 1e-3\n"
        "outcomes = [Outcome(Status.OK, None, e, 0.5, 0.5, 0, 0, 0.0, 1.0, 0.1) for e in errors]\n"
        "rows = by_setting(sweep, outcomes)\n"
        "print('numpy.ma' in sys.modules)\n"
        "assert [r.median_error for r in rows] == [float(np.median(errors[:4])),\n"
        "    float(np.median(errors[4:]))]\n"
    )
    found = subprocess.run([sys.executable, "-c", code], capture_output=True, text=True)
    assert found.returncode == 0, found.stderr
    assert found.stdout.strip() == "False"

"""Sweeps on local worker processes and on a Dask cluster: the same rows as the rollouts one by
one, whatever dies, and the workers' memory."""

import functools
import os
import struct
import subprocess
import sys

import pytest
from sweep_cases import TESTS, same, small_sweep

from formation.scenarios.cli import main
from formation.scenarios.spec.errors import ScenarioError
from formation.scenarios.spec.load import parse_toml, read_scenario_text
from formation.scenarios.sweep import (
    Status,
    execute,
    run_variant,
)

# Local Dask clusters, and the sanitizer build of tests/test_boundary.py, spawn processes of
# their own: in one test process, one after another, they never crowd the machine together.
pytestmark = pytest.mark.xdist_group("processes")


def test_a_local_cluster_sweep_equals_the_rollouts_one_by_one():
    sweep = small_sweep()
    assert len(sweep.variants) == 4
    seen = []
    outcomes = execute(sweep, workers=2, progress=lambda done, total: seen.append((done, total)))
    assert seen[-1] == (4, 4)
    alone = [run_variant(sweep.base, sweep.source, sweep.axes, v) for v in sweep.variants]
    same(outcomes, alone)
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

    sweep = small_sweep(seeds=1)
    task = functools.partial(crash_once, str(tmp_path / "crashed"))
    outcomes = execute(sweep, workers=2, task=task)
    assert (tmp_path / "crashed").exists()  # a worker did die
    alone = [run_variant(sweep.base, sweep.source, sweep.axes, v) for v in sweep.variants]
    same(outcomes, alone)


def test_without_dask_a_sweep_runs_on_local_processes(monkeypatch):
    import sys

    monkeypatch.setitem(sys.modules, "distributed", None)  # import distributed -> ImportError
    sweep = small_sweep(seeds=1)
    outcomes = execute(sweep, workers=2)
    alone = [run_variant(sweep.base, sweep.source, sweep.axes, v) for v in sweep.variants]
    same(outcomes, alone)
    with pytest.raises(ScenarioError, match="needs dask"):
        execute(sweep, scheduler="tcp://127.0.0.1:1")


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

    sweep = small_sweep(seeds=1)
    task = functools.partial(crash_always, str(tmp_path / "crashes"))
    with dask.config.set({"distributed.scheduler.allowed-failures": 1}):
        outcomes = execute(sweep, workers=2, task=task, batch=1)
    assert [o.status for o in outcomes] == [Status.OK, Status.FAILED]
    assert "worker died" in (outcomes[1].error or "")
    assert len((tmp_path / "crashes").read_text()) >= 1


def test_a_variant_beyond_its_workers_share_of_memory_is_a_failed_row(monkeypatch):
    """Each worker of a local cluster gets total/N memory, but the estimate checked the
    whole machine's: the variant killed its worker. It is now refused in the worker, a row."""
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


def test_workers_start_with_the_engine_loaded(monkeypatch):
    from sweep_chaos import engine_loaded_before

    monkeypatch.syspath_prepend(str(TESTS))
    sweep = small_sweep(seeds=1)
    outcomes = execute(sweep, workers=2, task=engine_loaded_before, batch=1)
    assert [o.error for o in outcomes] == ["True True True"] * len(sweep.variants)


def test_a_sweep_on_a_schedulers_cluster_equals_the_local_one():
    """The parsed scenarios travel to the cluster's workers, which start with nothing."""
    import logging

    from distributed import LocalCluster

    sweep = small_sweep()
    local = execute(sweep, workers=2)
    with LocalCluster(
        n_workers=1,
        threads_per_worker=1,
        processes=True,
        dashboard_address=None,
        silence_logs=logging.CRITICAL,
    ) as cluster:
        remote = execute(sweep, scheduler=cluster.scheduler_address, batch=3)
    same(remote, local)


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


FORKED_UNDER_CTRL_C = """
import os, signal, sys
from formation.scenarios.sweep import pool

signal.signal(signal.SIGINT, signal.default_int_handler)  # (ignored where started in background)
sooner = sys.argv[1] == "sooner"
parent, started, interrupts = os.getpid(), [], []
fork, close = os.fork, os.close


def interrupted():
    pid = fork()
    if pid:  # (the worker goes on as forked)
        started.append(pid)
        if not sooner:
            os.kill(os.getpid(), signal.SIGINT)  # lands as the worker is forked
    return pid


def close_interrupted(fd):
    if os.getpid() == parent and started and not interrupts:
        interrupts.append(fd)
        raise KeyboardInterrupt
    close(fd)


os.fork = interrupted
if sooner:
    os.close = close_interrupted
try:
    pool._start(pow, None)
    sys.exit("no KeyboardInterrupt")
except KeyboardInterrupt:
    pass
(stopped,) = started
try:
    os.waitpid(stopped, os.WNOHANG)
    sys.exit("the worker forked was not waited for")
except ChildProcessError:  # it ended, and was waited for
    pass
os.fork, os.close = fork, close
worker = pool._start(pow, None)
os.kill(worker.process.pid, signal.SIGINT)
worker.connection.send((0, (2, 3)))
assert worker.connection.recv() == (0, 8)
pool._stop([worker])
"""


@pytest.mark.parametrize("when", ["held", "sooner"])
def test_a_ctrl_c_while_a_worker_is_forked_is_not_lost(when):
    """The sweep's process ignored SIGINT while it forked each worker (so that the worker
    started ignoring it): a Ctrl-C in that window was lost, and the sweep ran on to exit 0 (the
    race of the group Ctrl-C test). It is now held until the fork is done, then raised, and
    the new worker is stopped; a worker still ignores a Ctrl-C of its own. A Ctrl-C raised
    before the fork is done (``sooner``: at the parent's first call after it) left the worker
    forked running, never waited for. In a fresh process of one thread, as the command's:
    SIGINT is blocked in this thread only, and under pytest-xdist another thread takes it, to
    be raised at any later moment."""
    done = subprocess.run(
        [sys.executable, "-c", FORKED_UNDER_CTRL_C, when], capture_output=True, text=True
    )
    assert done.returncode == 0, done.stderr


def test_a_local_sweep_imports_neither_multiprocessing_nor_socket(tmp_path):
    """Its workers are forked, and talk over pipes, by the operating system's own calls:
    multiprocessing's import, with socket's, cost the sweep 6 ms before its first fork."""
    code = (
        "import sys\n"
        "from formation.scenarios.cli import main\n"
        "argv = ['sweep', 'lines_and_arcs', '--set', 'followers[0].l=0.8,1.0', '--seeds', '2',\n"
        f"    '--no-plots', '--workers', '2', '--out', {str(tmp_path / 's')!r}]\n"
        "assert main(argv) == 0\n"
        "print('multiprocessing' in sys.modules, 'socket' in sys.modules)\n"
    )
    found = subprocess.run([sys.executable, "-c", code], capture_output=True, text=True)
    assert found.returncode == 0, found.stderr
    assert found.stdout.strip().splitlines()[-1] == "False False"


def test_a_worker_repeats_nothing_its_sweep_had_not_yet_written():
    """A worker forked while this process's output waited in its buffer holds a copy of it,
    which its own first write flushed: the text appeared twice. Buffers are flushed first."""
    code = (
        "import sys\n"
        "from formation.scenarios.sweep import pool\n"
        "def shout(k):\n"
        "    print(f'worker {k}', flush=True)\n"
        "    return k\n"
        "sys.stdout.write('waiting ')\n"
        "pool.run_batches(shout, [(0,)], 1, lambda i, r: None)\n"
    )
    buffered = {k: v for k, v in os.environ.items() if k != "PYTHONUNBUFFERED"}
    found = subprocess.run(
        [sys.executable, "-c", code], capture_output=True, text=True, env=buffered
    )
    assert found.returncode == 0, found.stderr
    assert found.stdout.count("waiting") == 1, found.stdout

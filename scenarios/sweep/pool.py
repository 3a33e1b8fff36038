"""Local worker processes forked from the sweep's own: each starts with everything this process
has imported and loaded (the compiled engine among it), so a worker costs a fork, not an
interpreter's start-up. Each is handed one batch at a time; a batch whose worker died is run
again on a fresh one, up to a number of times (as Dask does), and then given up. Forked
semaphores are unlinked at once, so no resource tracker process is started (one killed would
print a traceback per semaphore). Workers ignore Ctrl-C: the sweep's process stops them."""

import contextlib
import os
import signal
from collections import deque
from collections.abc import Callable, Sequence
from dataclasses import dataclass
from multiprocessing import get_context
from multiprocessing.connection import Connection, wait
from multiprocessing.process import BaseProcess
from typing import Any

ALLOWED_FAILURES = 3
"""A batch's worker may die this many times; the next death gives it up (Dask's default)."""

MEMORY_ENVIRONMENT = "FORMATION_WORKER_MEMORY"
"""Set in each worker: the bytes of memory it has to itself."""


@dataclass(frozen=True)
class Died:
    """What a batch gave when it was given up: its worker died ``deaths`` times on it."""

    deaths: int


@dataclass(frozen=True)
class Raised:
    """What a batch gave when its function raised: the exception, in words."""

    error: str


Finished = Callable[[int, Any], None]
"""Called with a batch's index and its result (or a :class:`Died` or :class:`Raised`)."""


def _serve(connection: Connection, function: Callable[..., Any], memory: int | None) -> None:
    """A worker: run ``function`` on each batch of arguments received, send back its result,
    until told to stop or the sweep's process is gone. It leaves without running this process's
    exit handlers (they are the sweep's: one removes its private compile cache)."""
    signal.signal(signal.SIGINT, signal.SIG_IGN)  # a Ctrl-C held since the fork: dropped
    signal.pthread_sigmask(signal.SIG_UNBLOCK, {signal.SIGINT})
    if memory is not None:
        os.environ[MEMORY_ENVIRONMENT] = str(memory)
    code = 0
    try:
        while True:
            job = connection.recv()
            if job is None:
                break
            index, args = job
            try:
                result = function(*args)
            except Exception as e:
                result = Raised(f"{type(e).__name__}: {e}".splitlines()[0])
            connection.send((index, result))
    except (EOFError, OSError):
        code = 1
    finally:
        os._exit(code)


@dataclass
class _Worker:
    process: BaseProcess
    connection: Connection
    batch: int | None = None


def _start(function: Callable[..., Any], memory: int | None) -> _Worker:
    """A worker forked with SIGINT blocked (a mask it inherits, and lifts once it ignores
    SIGINT). A Ctrl-C meanwhile waits for this process, which takes it as the fork is done
    (ignoring SIGINT here across the fork, as before, lost it: the sweep ran on to the end),
    and stops the new worker."""
    ours, theirs = get_context("fork").Pipe()
    process = get_context("fork").Process(
        target=_serve, args=(theirs, function, memory), daemon=True
    )
    before = signal.pthread_sigmask(signal.SIG_BLOCK, {signal.SIGINT})
    try:
        process.start()
    except BaseException:  # (a Ctrl-C another thread of this process took lands anywhere)
        signal.pthread_sigmask(signal.SIG_SETMASK, before)
        if process.pid is not None:
            process.kill()
            process.join()
        raise
    theirs.close()
    worker = _Worker(process, ours)
    try:
        signal.pthread_sigmask(signal.SIG_SETMASK, before)  # a Ctrl-C held meanwhile lands here
    except KeyboardInterrupt:
        _stop([worker])
        raise
    return worker


def run_batches(
    function: Callable[..., Any],
    batches: Sequence[tuple[Any, ...]],
    workers: int,
    finished: Finished,
    *,
    memory: int | None = None,
    allowed_failures: int = ALLOWED_FAILURES,
) -> None:
    """``function(*batch)`` of every batch on ``workers`` forked processes (each with
    ``memory`` bytes to itself), ``finished`` called in this process as each ends."""
    waiting = deque(range(len(batches)))
    deaths = [0] * len(batches)
    pool: list[_Worker] = []
    try:
        for _ in range(min(workers, len(batches))):  # each stopped below, however this ends
            pool.append(_start(function, memory))
        while any(w.batch is not None for w in pool) or waiting:
            for i, worker in enumerate(pool):
                if worker.batch is None and waiting:
                    if not worker.process.is_alive():  # died idle (killed from outside)
                        worker.connection.close()
                        worker = pool[i] = _start(function, memory)
                    worker.batch = waiting.popleft()
                    with contextlib.suppress(OSError):  # it died: its sentinel tells
                        worker.connection.send((worker.batch, batches[worker.batch]))
            busy = [w for w in pool if w.batch is not None]
            ready = set(wait([w.connection for w in busy] + [w.process.sentinel for w in busy]))
            for worker in busy:
                if worker.connection in ready:
                    try:
                        index, result = worker.connection.recv()
                    except (EOFError, OSError):  # it died: below
                        pass
                    else:
                        worker.batch = None
                        finished(index, result)
                        continue
                lost = worker.batch
                if lost is None or worker.process.is_alive():
                    continue
                deaths[lost] += 1
                if deaths[lost] > allowed_failures:
                    finished(lost, Died(deaths[lost]))
                else:
                    waiting.appendleft(lost)
                worker.connection.close()
                pool[pool.index(worker)] = _start(function, memory)
    finally:
        _stop(pool)


def _stop(pool: list[_Worker]) -> None:
    """Stop the workers: idle ones are told to, busy ones (an interrupt) killed; and wait for
    each to end (its CPU time then counts as this process's children's)."""
    for worker in pool:
        with contextlib.suppress(OSError, ValueError):
            if worker.batch is None:
                worker.connection.send(None)
            else:
                worker.process.kill()
    for worker in pool:
        worker.process.join()
        worker.connection.close()

"""Local worker processes forked from the sweep's own: each starts with everything this process
has imported and loaded (the compiled engine among it), so a worker costs a fork, not an
interpreter's start-up. Each is handed one batch at a time over a pipe, its result sent back
over another; a batch whose worker died is run again on a fresh one, up to a number of times
(as Dask does), and then given up. Workers ignore Ctrl-C: the sweep's process stops them. The
pipes and processes are the operating system's own: multiprocessing's import (with socket's)
costs a sweep 6 ms before its first fork, and none of its machinery is needed here."""

import contextlib
import os
import pickle
import select
import signal
import struct
import sys
from collections import deque
from collections.abc import Callable, Sequence
from dataclasses import dataclass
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


_HEADER = struct.Struct("!Q")


class Connection:
    """One end of a worker's pipes: pickled messages, each after its length."""

    def __init__(self, receive: int, send: int) -> None:
        self.receive, self.send_to = receive, send

    def fileno(self) -> int:
        return self.receive

    def send(self, message: Any) -> None:
        data = pickle.dumps(message, pickle.HIGHEST_PROTOCOL)
        view = memoryview(_HEADER.pack(len(data)) + data)
        while view:
            view = view[os.write(self.send_to, view) :]

    def recv(self) -> Any:
        (size,) = _HEADER.unpack(self._read(_HEADER.size))
        return pickle.loads(self._read(size))

    def _read(self, size: int) -> bytes:
        parts, left = [], size
        while left:
            part = os.read(self.receive, left)
            if not part:
                raise EOFError("the other end is closed")
            parts.append(part)
            left -= len(part)
        return b"".join(parts)

    def close(self) -> None:
        """Close both pipes, once (a number closed may be a new pipe's by a second call)."""
        for fd in (self.receive, self.send_to):
            if fd >= 0:
                with contextlib.suppress(OSError):
                    os.close(fd)
        self.receive = self.send_to = -1


@dataclass
class Process:
    """A forked worker process, by its ``pid``; ``exitcode`` once it has ended and been
    reaped."""

    pid: int
    exitcode: int | None = None

    def is_alive(self) -> bool:
        if self.exitcode is None:
            done, status = os.waitpid(self.pid, os.WNOHANG)
            if done:
                self.exitcode = os.waitstatus_to_exitcode(status)
        return self.exitcode is None

    def kill(self) -> None:
        if self.exitcode is None:
            os.kill(self.pid, signal.SIGKILL)

    def join(self) -> None:
        if self.exitcode is None:
            _, status = os.waitpid(self.pid, 0)
            self.exitcode = os.waitstatus_to_exitcode(status)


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
    process: Process
    connection: Connection
    batch: int | None = None


def _start(
    function: Callable[..., Any], memory: int | None, others: Sequence[_Worker] = ()
) -> _Worker:
    """A worker forked with SIGINT blocked (a mask it inherits, and lifts once it ignores
    SIGINT), closing its copies of the ``others``' pipes (so that each sees the sweep's
    process end). A Ctrl-C meanwhile waits for this process, which takes it as the fork is
    done (ignoring SIGINT here across the fork, as before, lost it: the sweep ran on to the
    end), and stops the new worker."""
    for stream in (sys.stdout, sys.stderr):  # nothing of this process's for a worker to repeat
        with contextlib.suppress(AttributeError, ValueError, OSError):
            stream.flush()
    before = signal.pthread_sigmask(signal.SIG_BLOCK, {signal.SIGINT})
    opened: list[int] = []  # pipe ends not yet closed nor owned by the worker's connection
    pid = 0
    worker: _Worker | None = None
    try:
        jobs, results = os.pipe(), os.pipe()
        opened += [*jobs, *results]
        pid = os.fork()
        if pid == 0:  # the worker; it never returns
            try:
                for other in others:
                    other.connection.close()
                os.close(jobs[1])
                os.close(results[0])
                _serve(Connection(jobs[0], results[1]), function, memory)
            finally:
                os._exit(1)
        for fd in (jobs[0], results[1]):
            opened.remove(fd)
            os.close(fd)
        worker = _Worker(Process(pid), Connection(results[0], jobs[1]))
        opened.clear()
        signal.pthread_sigmask(signal.SIG_SETMASK, before)  # a Ctrl-C held meanwhile lands here
    except BaseException:
        # Also where a Ctrl-C came sooner: this thread blocks SIGINT, another may take it.
        if worker is not None:
            _stop([worker])
        elif pid:
            forked = Process(pid)
            forked.kill()
            forked.join()
        for fd in opened:
            os.close(fd)
        signal.pthread_sigmask(signal.SIG_SETMASK, before)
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
            pool.append(_start(function, memory, pool))
        while any(w.batch is not None for w in pool) or waiting:
            for i, worker in enumerate(pool):
                if worker.batch is None and waiting:
                    if not worker.process.is_alive():  # died idle (killed from outside)
                        worker.connection.close()
                        worker = pool[i] = _start(function, memory, pool)
                    worker.batch = waiting.popleft()
                    with contextlib.suppress(OSError):  # it died: its pipe's end tells
                        worker.connection.send((worker.batch, batches[worker.batch]))
            busy = [w for w in pool if w.batch is not None]
            ready = set(_ready([w.connection for w in busy]))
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
                pool[pool.index(worker)] = _start(function, memory, pool)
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


def _ready(connections: list[Connection]) -> list[Connection]:
    """Those of ``connections`` with a message or an end (their worker died) to read."""
    readable: list[Connection] = select.select(connections, [], [])[0]
    return readable

"""The ``formation`` command (``python -m formation``, or the ``formation`` script)."""

import os
import sys

from formation.interrupts import install

EXIT_INTERRUPTED = 130
THREAD_TIMEOUT = "OPENBLAS_THREAD_TIMEOUT"


def _import_numpy() -> None:
    """Import NumPy with its OpenBLAS threads sleeping as soon as they are idle: each starts
    spinning 2**28 cycles for work when NumPy is imported, 0.06 s of CPU on every command
    (none multiplies matrices large enough to need them). The variable is left as it was
    afterwards: CasADi's own OpenBLAS, loaded later for Ipopt's plans, reads it as it loads,
    and its threads stay as they were. A user's own setting stands for both."""
    own = THREAD_TIMEOUT in os.environ
    os.environ.setdefault(THREAD_TIMEOUT, "4")
    try:
        import numpy  # noqa: F401
    finally:
        if not own:
            del os.environ[THREAD_TIMEOUT]


def entry() -> None:
    """Take over Ctrl-C before the heavy imports, then run the command."""
    interrupts = install()
    try:
        _import_numpy()
        from formation.scenarios.cli import main

        code = main()
    except KeyboardInterrupt:
        code = EXIT_INTERRUPTED
    if interrupts.seen or code == EXIT_INTERRUPTED:
        if code != EXIT_INTERRUPTED:  # swallowed on the way, after the output was complete
            print("formation: interrupted", file=sys.stderr)
        else:
            print("formation: interrupted; no output was left half written", file=sys.stderr)
        code = EXIT_INTERRUPTED
    # Leave without the interpreter's finalisation: it restores SIGINT's default action first,
    # so a Ctrl-C in its last tenth of a second (casadi's and matplotlib's teardown) would kill
    # a finished run with no word. Everything the command wrote is closed by now.
    sys.stdout.flush()
    sys.stderr.flush()
    os._exit(code)


if __name__ == "__main__":
    entry()

"""The ``formation`` command (``python -m formation``, or the ``formation`` script)."""

import os
import sys

from formation.interrupts import install

EXIT_INTERRUPTED = 130


def entry() -> None:
    """Take over Ctrl-C before the heavy imports, then run the command."""
    interrupts = install()
    # OpenBLAS starts a thread per core when NumPy is imported, each spinning 2**28 cycles for
    # work before it sleeps: 0.06 s of CPU on every command. Threads that sleep at once still
    # wake for a large product (the centralized plan's). A user's own setting is kept.
    os.environ.setdefault("OPENBLAS_THREAD_TIMEOUT", "4")
    try:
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

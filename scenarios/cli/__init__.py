"""The ``formation`` command: its arguments and the thin command that calls the library."""

from formation.scenarios.cli.command import main

__all__ = ["main"]

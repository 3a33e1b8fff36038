"""``python -m formation``: the ``formation`` command."""

from formation.scenarios.cli import entry

entry()

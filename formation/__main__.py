"""``python -m formation``: the ``formation`` command."""

import sys

from formation.scenarios.cli import main

sys.exit(main())

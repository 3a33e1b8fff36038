"""What every benchmark does with its result: print it as JSON, and with ``--out`` also write
it to a results file (``benchmarks/results/*.json``, read by the docs and their tests)."""

import json
from pathlib import Path
from typing import Any


def report(result: dict[str, Any], out: Path | None) -> None:
    """Print ``result`` as indented JSON; also write it, newline-terminated, to ``out``."""
    text = json.dumps(result, indent=2)
    if out is not None:
        out.write_text(text + "\n")
    print(text)

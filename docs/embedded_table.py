"""The table of docs/generated-c.md's embedded controller, from benchmarks/results/embedded.json
(`python docs/embedded_table.py` prints it; tests/test_docs_numbers.py keeps them equal)."""

import json
from pathlib import Path
from typing import Any

RESULTS = Path(__file__).resolve().parent.parent / "benchmarks" / "results" / "embedded.json"


def _difference(value: float) -> str:
    return "0 (bit for bit)" if value == 0 else f"{value:.1e}"


def rows(result: dict[str, Any]) -> list[str]:
    lines = []
    for real in ("double", "float"):
        build = result[real]
        arm = build["arm"]
        cells = [
            real,
            _difference(build["host"]["max_abs_difference"]),
            _difference(arm["max_abs_difference"]),
            f"{arm['controller_size']['text']:,} B",
            f"{arm['stack_bytes']:,} B",
            f"{arm['instructions_per_step']:,.0f}",
        ]
        lines.append("| " + " | ".join(cells) + " |")
    return lines


if __name__ == "__main__":
    print("\n".join(rows(json.loads(RESULTS.read_text()))))

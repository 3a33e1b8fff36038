"""The tables of docs/generated-c.md's embedded controller, from benchmarks/results/embedded.json:
the replays, and the controller's code size per exported configuration (`python
docs/embedded_table.py` prints their rows; tests/test_docs_numbers.py keeps them equal)."""

import json
from pathlib import Path
from typing import Any

RESULTS = Path(__file__).resolve().parent.parent / "benchmarks" / "results" / "embedded.json"


def _difference(value: float) -> str:
    return "0 (bit for bit)" if value == 0 else f"{value:.1e}"


def _bytes(size: int) -> str:
    return f"{size:,} B"


def size_rows(result: dict[str, Any]) -> list[str]:
    """One row an export: the whole one, then each configuration alone; text in double and
    float."""
    sizes = result["code_text"]
    lines = []
    for key in sizes["double"]:
        name = f"all {len(sizes['double']) - 1} (the default)" if key == "all" else f"`{key}`"
        cells = [name, _bytes(sizes["double"][key]), _bytes(sizes["float"][key])]
        lines.append("| " + " | ".join(cells) + " |")
    return lines


def replay_rows(result: dict[str, Any]) -> list[str]:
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


def rows(result: dict[str, Any]) -> list[str]:
    """Every row the page quotes."""
    return replay_rows(result) + size_rows(result)


if __name__ == "__main__":
    print("\n".join(rows(json.loads(RESULTS.read_text()))))

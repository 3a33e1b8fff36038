"""docs/robustness.md's sweep example, made from ``benchmarks/results/sweep_example.json`` (which
``python benchmarks/sweep_example.py --out benchmarks/results/sweep_example.json`` writes):
``python docs/sweep_example_table.py`` prints the block, ``--write`` puts it in the page between its
markers, and tests/test_sweep_example_doc.py fails when they differ."""

import argparse
import json
from pathlib import Path
from typing import Any

from measured import between

ROOT = Path(__file__).resolve().parent.parent
PAGE = ROOT / "docs" / "robustness.md"
RESULTS = ROOT / "benchmarks" / "results" / "sweep_example.json"
BEGIN = "<!-- sweep example: written by docs/sweep_example_table.py; do not edit -->"
END = "<!-- end of sweep example -->"


def block(example: dict[str, Any]) -> str:
    """The page's block: the command, the table it printed, and how long it took."""
    return "\n".join(
        [
            BEGIN,
            "```text",
            f"$ {example['command']}",
            *example["table"],
            "```",
            "",
            f"({example['rollouts']} rollouts in {example['wall_s']:.1f} s of wall time on "
            f"{example['cores']} cores, start-up included.)",
            END,
        ]
    )


def page_block(text: str) -> str:
    """The block in ``text``, markers included."""
    return between(text, BEGIN, END)


def main() -> None:
    parser = argparse.ArgumentParser(description=__doc__)
    parser.add_argument("--write", action="store_true", help="rewrite the page's block")
    args = parser.parse_args()
    made = block(json.loads(RESULTS.read_text()))
    if args.write:
        text = PAGE.read_text()
        PAGE.write_text(text.replace(page_block(text), made))
    else:
        print(made)


if __name__ == "__main__":
    main()

"""Rewrite every marked number in the README and docs/ from its results file:
``11.0<!-- replanning.json warm.median_s ms.1f -->`` becomes the value at ``warm.median_s`` of
``benchmarks/results/replanning.json``, formatted ``.1f`` in ms. ``--write`` writes the pages;
without it, the numbers that would change are printed (``tests/test_docs_numbers.py`` fails
while any would)."""

import argparse
import json
import re
from pathlib import Path

ROOT = Path(__file__).resolve().parent.parent
QUOTE = re.compile(r"([-\d.,]+)(<!-- (\w+\.json) ([\w.]+) (\S+) -->)")


def _value(data: object, path: str) -> float:
    for part in path.split("."):
        data = data[int(part)] if isinstance(data, list) else data[part]  # type: ignore[index]
    return float(data)  # type: ignore[arg-type]


def quoted(match: re.Match[str]) -> str:
    """The number ``match``'s marker says, with the marker."""
    file, path, spec = match.group(3), match.group(4), match.group(5)
    value = _value(json.loads((ROOT / "benchmarks" / "results" / file).read_text()), path)
    if spec.startswith("ms"):
        value, spec = 1e3 * value, spec[2:]
    return format(value, spec) + match.group(2)


def main() -> None:
    parser = argparse.ArgumentParser(description=__doc__)
    parser.add_argument("--write", action="store_true", help="rewrite the pages")
    args = parser.parse_args()
    for page in [ROOT / "README.md", *sorted((ROOT / "docs").glob("*.md"))]:
        text = page.read_text()
        new = QUOTE.sub(quoted, text)
        for old, now in zip(QUOTE.finditer(text), QUOTE.finditer(new), strict=True):
            if old.group(1) != now.group(1):
                where = f"{old.group(3)} {old.group(4)}"
                print(f"{page.name}: {old.group(1)} -> {now.group(1)} ({where})")
        if args.write and new != text:
            page.write_text(new)


if __name__ == "__main__":
    main()

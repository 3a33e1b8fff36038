"""Short modules with one job each: no Python file of the tree (the package's folders, the
tests, benchmarks and docs scripts) is over 400 lines."""

from pathlib import Path

ROOT = Path(__file__).parent.parent
FOLDERS = ("src", "planner", "control", "scenarios", "tests", "benchmarks", "docs")
LIMIT = 400


def test_no_python_file_is_over_400_lines():
    sizes = {
        str(source.relative_to(ROOT)): len(source.read_text().splitlines())
        for folder in FOLDERS
        for source in (ROOT / folder).rglob("*.py")
    }
    assert len(sizes) > 100
    assert {name: n for name, n in sizes.items() if n > LIMIT} == {}

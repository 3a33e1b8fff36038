"""README's sample output of ``formation run``, made by running that command:
``python docs/sample_output.py`` prints it, ``--write`` puts it in README.md between its
markers, and tests/test_docs_numbers.py runs the command again and fails when what it prints
differs (but for the seconds things took, which no two runs share, and the line saying the
rollout was compiled, which a run prints only when the compile cache does not hold it yet)."""

import argparse
import re
import subprocess
import sys
import tempfile
from pathlib import Path

from measured import between

ROOT = Path(__file__).resolve().parent.parent
README = ROOT / "README.md"
BEGIN = "<!-- sample output: written by docs/sample_output.py; do not edit -->"
END = "<!-- end of sample output -->"
COMMAND = ["formation", "run"]
_SECONDS = re.compile(r"\b\d+\.\d+ s\b")
_COMPILED = re.compile(
    r"^formation: compiled the (?:rollout|planner.s \w+ functions) in .*\n", re.M
)
"""A line said only when the compile cache had no build (the rollout's, the planner's)."""


def run_output() -> str:
    """What ``formation run`` prints (stderr and stdout, in order) in a fresh folder."""
    with tempfile.TemporaryDirectory() as folder:
        done = subprocess.run(
            [sys.executable, "-m", "formation", *COMMAND[1:]],
            cwd=folder,
            stdout=subprocess.PIPE,
            stderr=subprocess.STDOUT,
            text=True,
            check=True,
        )
    return done.stdout.replace("\r", "\n").strip()


def block(output: str) -> str:
    """The README's block for ``output``: the command, then what it printed."""
    return "\n".join([BEGIN, "```text", f"$ {' '.join(COMMAND)}", output, "```", END])


def without_seconds(text: str) -> str:
    """``text`` with every duration ("0.099 s") made alike and without the compile's line."""
    return _SECONDS.sub("<t> s", _COMPILED.sub("", text))


def readme_block(text: str) -> str:
    return between(text, BEGIN, END)


def main() -> None:
    parser = argparse.ArgumentParser(description=__doc__)
    parser.add_argument("--write", action="store_true", help="put it in README.md")
    args = parser.parse_args()
    made = block(run_output())
    if args.write:
        text = README.read_text()
        README.write_text(text.replace(readme_block(text), made))
    print(made)


if __name__ == "__main__":
    main()

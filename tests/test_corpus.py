"""A generated corpus of bad scenario files, walked as an adversary would: each mutation of the
user's scenario (every key deleted, or given a value of the wrong kind, out of range, huge, or
with control characters) is run by the command. Each ends with a documented exit code; a
refusal is one line of bounded length; a run prints strict JSON with no NaN."""

import json
import math
import tomllib

from fixtures import USER_SCENARIO, key_paths, mutate, toml_dump

from formation.scenarios.cli import main

POISONS: tuple[object, ...] = (
    -1.0,
    0,
    10**400,
    1e-320,
    "x\u009by",
    "a\nb",
    [1.0],
    {"x": 1.0},
    True,
)
DOCUMENTED = {0, 2, 3, 4}


def _corpus() -> list[tuple[str, str]]:
    data = tomllib.loads(USER_SCENARIO)
    cases = []
    for path in key_paths(data):
        label = ".".join(str(p) for p in path)
        for poison in ("delete", *POISONS):
            changed = tomllib.loads(USER_SCENARIO)
            mutate(changed, path, poison, poison == "delete")
            try:
                text = toml_dump(changed)
            except (TypeError, ValueError):
                continue
            cases.append((f"{label}={poison!r}"[:80], text))
    return cases


CORPUS = _corpus()


def _refuse(constant: str) -> None:
    raise AssertionError(f"{constant} in the JSON")


def test_the_corpus_is_large():
    assert len(CORPUS) >= 300


def test_every_bad_file_ends_as_documented(tmp_path, capsys):
    for k, (label, text) in enumerate(CORPUS):
        path = tmp_path / f"case{k}.toml"
        path.write_text(text)
        out = tmp_path / f"out{k}"
        code = main(["run", str(path), "--no-plots", "--json", "--out", str(out)])
        captured = capsys.readouterr()
        assert code in DOCUMENTED, (label, code, captured.err[-300:])
        if code == 2:
            lines = captured.err.strip().splitlines()
            assert len(lines[-1]) <= 400 and "\x1b" not in captured.err, label
            assert "Traceback" not in captured.err, label
        elif captured.out.strip():
            data = json.loads(captured.out, parse_constant=_refuse)
            assert math.isfinite(data["final_shape_error"]), label

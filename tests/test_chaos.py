"""The command off the happy path, as an adversary would use it: every failure is one line and a
documented exit code (0 ok, 2 bad input, 3 no plan, 4 diverged, 130 interrupted), nothing it
did not write is ever deleted, and every number it writes is finite."""

import math
import os
import subprocess
import sys
import tomllib
from pathlib import Path

import numpy as np
import pytest
from commands import formation_cli, one_line_error, strict_json, write_scenario
from fixtures import SMALL_SCENARIO, builtin_text, key_paths, mutate, toml_dump

from formation.scenarios import loads_scenario
from formation.scenarios.cli import main
from formation.scenarios.spec.errors import ScenarioError

# --- names and numbers ------------------------------------------------------------------


@pytest.mark.parametrize(
    "name", ["..", "../../x", "/abs/path", "a/b", "a\\\\b", ".hidden", "a\\u0000b", " "]
)
def test_a_name_is_not_a_path(tmp_path, capsys, monkeypatch, name):
    text = SMALL_SCENARIO.replace('name = "small"', f'name = "{name}"')
    monkey = tmp_path / "cwd"
    monkey.mkdir()
    monkeypatch.chdir(monkey)
    assert main(["run", str(write_scenario(tmp_path, text)), "--no-plots"]) == 2
    assert ": name: " in one_line_error(capsys)
    assert not any(monkey.iterdir())


def _numeric_paths(data: dict) -> list[tuple]:
    found = []
    for path in key_paths(data):
        value = data
        for key in path:
            value = value[key]
        if (isinstance(value, int | float) and not isinstance(value, bool)) or (
            isinstance(value, list) and value and isinstance(value[0], int | float)
        ):
            found.append(path)
    return found


def _dotted(path: tuple) -> str:
    text = ""
    for key in path:
        text += f"[{key}]" if isinstance(key, int) else (f".{key}" if text else key)
    return text


def _poisoned(value: object, poison: float) -> object:
    """``value`` with its first number replaced by ``poison`` (in nested arrays too)."""
    if isinstance(value, list):
        return [_poisoned(value[0], poison), *value[1:]]
    return poison


@pytest.mark.parametrize("poison", [math.nan, math.inf, -math.inf])
def test_nan_and_inf_are_refused_everywhere_naming_the_key(poison):
    checked = 0
    for name, text in builtin_text().items():
        for path in _numeric_paths(tomllib.loads(text)):
            data = tomllib.loads(text)
            target = data
            for key in path[:-1]:
                target = target[key]
            mutate(data, path, _poisoned(target[path[-1]], poison), False)
            with pytest.raises(ScenarioError) as refused:
                loads_scenario(toml_dump(data), f"{name}.toml")
            assert _dotted(path) in refused.value.key, (name, path, str(refused.value))
            assert "finite" in refused.value.message or "integer" in refused.value.message
            checked += 1
    assert checked > 150  # every numeric key of every built-in scenario


def test_nan_in_a_sweep_setting_is_refused(tmp_path, capsys):
    scenario = write_scenario(tmp_path, SMALL_SCENARIO)
    assert main(["sweep", str(scenario), "--set", "followers[0].l=1.0,nan"]) == 2
    assert "finite" in one_line_error(capsys)


@pytest.mark.parametrize(
    ("edit", "key"),
    [
        (("duration = 2.0", "duration = 1e6"), "duration"),
        (("dt = 0.02", "dt = 1e-7"), "duration"),
        (("[leader]", "[planner]\nintervals = 1000000000\n[leader]"), "planner"),
        (("v = 1.0\nw = 0.1", "goal = [5, 0, 0]"), None),
    ],
)
def test_sizes_are_checked_before_any_work(tmp_path, capsys, edit, key):
    text = SMALL_SCENARIO.replace(*edit)
    if key == "planner":
        text = text.replace("v = 1.0\nw = 0.1", "goal = [5, 0, 0]")
    code = main(
        ["run", str(write_scenario(tmp_path, text)), "--out", str(tmp_path / "o"), "--no-plots"]
    )
    if key is None:  # the control: the same scenario, planned, in range
        assert code == 0
        return
    assert code == 2
    line = one_line_error(capsys)  # one line: no "planning" or "simulating" before it
    assert f": {key}" in line
    if edit[1].startswith("dt"):
        assert "GiB" in line or "steps" in line


def test_huge_teams_are_refused_by_their_memory_estimate(tmp_path, capsys):
    followers = "".join(
        f'\n[[followers]]\nname = "F{i}"\nlaw = "l-psi"\nleader = "A"\nl = {1 + i * 0.01}\n'
        f"psi = 3.0\n"
        for i in range(5000)
    )
    text = SMALL_SCENARIO.replace("duration = 2.0", "duration = 400.0") + followers
    assert main(["run", str(write_scenario(tmp_path, text)), "--no-plots"]) == 2
    assert "GiB of memory" in one_line_error(capsys)


PLANNED = SMALL_SCENARIO.replace("v = 1.0\nw = 0.1", "goal = [5, 0, 0]")


@pytest.mark.parametrize(
    ("text", "what"),
    [
        ("a = " + "[" * 5000 + "]" * 5000, "nested"),
        (SMALL_SCENARIO.replace("[robot]", "[robot]\nd = 0.1\n"), "TOML"),
        (PLANNED + "\n[planner]\ndegree = 10\n", "planner.degree: must be an integer in [1, 9]"),
        (SMALL_SCENARIO.replace("psi = 2.5", "psi = inf"), "finite"),
        (SMALL_SCENARIO + "\n[safety]\ndwell = nan\n", "finite"),
    ],
)
def test_bad_files_are_one_line_and_exit_2(tmp_path, capsys, text, what):
    assert main(["run", str(write_scenario(tmp_path, text)), "--no-plots"]) == 2
    assert what in one_line_error(capsys)


def test_a_malformed_cc_is_bad_input(tmp_path, capsys, monkeypatch):
    monkeypatch.setenv("CC", "gcc '-O2")
    monkeypatch.setenv("FORMATION_CACHE", str(tmp_path / "cache"))
    scenario = write_scenario(tmp_path, SMALL_SCENARIO)
    assert main(["run", str(scenario), "--out", str(tmp_path / "o"), "--no-plots"]) == 2
    assert "$CC" in one_line_error(capsys)
    assert not (tmp_path / "o").exists()


# --- edge sizes and divergence ----------------------------------------------------------

ALONE = """\
name = "alone"
duration = 4.0
dt = 0.01

[robot]
d = 0.1
radius = 0.2

[leader]
name = "R1"
start = [0, 0, 0]
"""


@pytest.mark.parametrize(
    "extra",
    [
        "goal = [3, 0, 0]\n",
        "v = 0.5\n",
        'v = 0.5\n\n[[followers]]\nname = "R2"\nlaw = "l-psi"\nleader = "R1"\nl = 1.0\npsi = 3.0\n',
        'v = 0.5\n\n[[followers]]\nname = "R2"\nlaw = "l-psi"\nleader = "R1"\nl = 1.0\n'
        'psi = 3.14159\n\n[[followers]]\nname = "R3"\nlaw = "l-l"\nleaders = ["R1", "R2"]\n'
        "l = [2.0, 1.0]\nstart = [-2.0, 0.0, 0.0]\n",
    ],
    ids=["leader alone, planned", "leader alone, given", "one follower", "colinear l-l"],
)
def test_edge_sizes_run_and_summarise_cleanly(tmp_path, extra):
    out = tmp_path / "out"
    assert main(["run", str(write_scenario(tmp_path, ALONE + extra)), "--out", str(out)]) == 0
    summary = strict_json(out / "summary.json")
    assert summary["diverged"] is None and summary["collisions"] == 0
    assert summary["final_shape_error"] < 1e-2
    with np.load(out / "trajectory.npz") as arrays:
        assert np.isfinite(arrays["pose"]).all()


def test_a_diverging_rollout_stops_and_exits_4(tmp_path, capsys):
    text = SMALL_SCENARIO.replace("psi = 2.5", "psi = 2.5\ngains = [1e6, 1e6]")
    out = tmp_path / "out"
    assert main(["run", str(write_scenario(tmp_path, text)), "--out", str(out), "--no-plots"]) == 4
    err = capsys.readouterr().err
    assert "formation: diverged: B left the sane bounds" in err and "Traceback" not in err
    summary = strict_json(out / "summary.json")
    assert summary["diverged"]["robot"] == "B"
    with np.load(out / "trajectory.npz") as arrays:
        assert len(arrays["t"]) < 101  # kept up to the divergence, not the 2 s asked for
        assert np.isfinite(arrays["pose"]).all()


def test_summary_json_is_strict_json_for_every_builtin(tmp_path):
    for name in ("obstacle_line", "corridor", "formation_change"):
        out = tmp_path / name
        assert main(["run", name, "--out", str(out), "--no-plots"]) == 0
        strict_json(out / "summary.json")


# --- the compile cache ------------------------------------------------------------------

RACE = """
import sys
from formation.control.engine.compiler import build_shared
build = build_shared("double formation_twice(double x) { return 2 * x; }\\n", "t",
                     symbols=("formation_twice",))
print(build.path, build.compiled, build.compile_time_s)
"""


def test_processes_racing_on_a_fresh_cache_all_succeed(tmp_path):
    """All succeed on one library; each that ran the compiler says so with its time (11 of 12
    reported 0 s before, although all had compiled)."""
    cache, log = tmp_path / "cache", tmp_path / "compiles.log"
    wrapper = tmp_path / "cc-logged"
    wrapper.write_text(f'#!/bin/sh\necho x >> "{log}"\nexec cc "$@"\n')
    wrapper.chmod(0o755)
    env = {**os.environ, "FORMATION_CACHE": str(cache), "CC": str(wrapper)}
    racers = [
        subprocess.Popen(
            [sys.executable, "-c", RACE], env=env, stdout=subprocess.PIPE, stderr=subprocess.PIPE
        )
        for _ in range(12)
    ]
    results = [r.communicate(timeout=120) for r in racers]
    assert [r.returncode for r in racers] == [0] * 12, [e for _, e in results]
    paths = {out.split()[0] for out, _ in results}
    assert len(paths) == 1
    assert [p.name for p in cache.iterdir()] == [Path(paths.pop().decode()).parent.name]
    said = [(out.split()[1] == b"True", float(out.split()[2])) for out, _ in results]
    assert all((seconds > 0) == compiled for compiled, seconds in said)
    assert sum(compiled for compiled, _ in said) == len(log.read_text().splitlines()) >= 1


def _built_elsewhere(cache: Path, source: str, name: str) -> Path:
    """Build in another process, as an earlier run did: a library mapped into this process
    and then damaged in place would crash it, whatever the cache did."""
    script = (
        "import sys\nfrom formation.control.engine.compiler import build_shared\n"
        "print(build_shared(sys.argv[1], sys.argv[2]).path)\n"
    )
    env = {**os.environ, "FORMATION_CACHE": str(cache)}
    done = subprocess.run(
        [sys.executable, "-c", script, source, name],
        env=env,
        capture_output=True,
        text=True,
        check=True,
    )
    return Path(done.stdout.strip())


@pytest.mark.parametrize("damage", ["truncated", "empty", "foreign", "no manifest"])
def test_a_damaged_cache_entry_is_rebuilt(tmp_path, monkeypatch, damage):
    import ctypes

    from formation.control.engine.compiler import build_shared

    source = "double formation_twice(double x) { return 2 * x; }\n"
    library = _built_elsewhere(tmp_path / "cache", source, "t")
    if damage == "truncated":
        library.write_bytes(library.read_bytes()[:100])
    elif damage == "empty":
        library.write_bytes(b"")
    elif damage == "foreign":
        other = _built_elsewhere(tmp_path / "other", "int formation_o(void) { return 1; }\n", "o")
        library.write_bytes(other.read_bytes())
    else:
        (library.parent / "manifest.json").unlink()
    monkeypatch.setenv("FORMATION_CACHE", str(tmp_path / "cache"))
    again = build_shared(source, "t", symbols=("formation_twice",))
    assert again.compiled and again.path.parent == library.parent
    twice = ctypes.CDLL(str(again.path)).formation_twice
    twice.restype, twice.argtypes = ctypes.c_double, [ctypes.c_double]
    assert twice(1.5) == 3.0
    assert not build_shared(source, "t", symbols=("formation_twice",)).compiled
    assert [p.name for p in (tmp_path / "cache").iterdir()] == [library.parent.name]


def test_a_run_on_a_corrupt_cache_still_runs_compiled(tmp_path):
    write_scenario(tmp_path, SMALL_SCENARIO)
    env = {**os.environ, "FORMATION_CACHE": str(tmp_path / "cache"), "MPLBACKEND": "Agg"}
    first = formation_cli("run", "s.toml", "--out", "a", "--no-plots", cwd=tmp_path, env=env)
    assert first.returncode == 0, first.stderr
    for library in (tmp_path / "cache").rglob("*.so"):
        library.write_bytes(b"\x7fELF garbage")
    again = formation_cli("run", "s.toml", "--out", "b", "--no-plots", cwd=tmp_path, env=env)
    assert again.returncode == 0, again.stderr
    summary = strict_json(tmp_path / "b" / "summary.json")
    assert summary["simulate"]["backend"] == "c" and summary["simulate"]["compile_time_s"] > 0


# --- sweeps -----------------------------------------------------------------------------


def test_a_failing_variant_is_a_row_and_the_rest_finish(tmp_path, capsys):
    scenario = write_scenario(tmp_path, SMALL_SCENARIO)
    out = tmp_path / "sweep"
    gains = "followers[0].gains=[2.0, 2.0],[1e6, 1e6]"
    assert main(["sweep", str(scenario), "--set", gains, "--out", str(out), "--workers", "1"]) == 0
    import csv

    with (out / "sweep.csv").open() as handle:
        rows = list(csv.DictReader(handle))
    assert [r["status"] for r in rows] == ["ok", "diverged"]
    assert rows[0]["error"] == "" and "B at t = " in rows[1]["error"]


def test_a_variant_that_raises_is_its_own_outcome(monkeypatch):
    import formation.scenarios.sweep.runner as sweep_module
    from formation.scenarios.sweep import Status, Variant, run_variant

    def broken(scenario: object) -> None:
        raise RuntimeError("a bug in one variant")

    monkeypatch.setattr(sweep_module, "run", broken)
    outcome = run_variant(tomllib.loads(SMALL_SCENARIO), "s.toml", (), Variant((), 0))
    assert outcome.status is Status.FAILED and outcome.error == "RuntimeError: a bug in one variant"
    assert math.isnan(outcome.final_shape_error)


@pytest.mark.timeout(60)  # a hang fails here, not a slow machine
def test_an_unreachable_scheduler_fails_fast(tmp_path, capsys):
    pytest.importorskip("distributed")
    scenario = write_scenario(tmp_path, SMALL_SCENARIO)
    code = main(
        ["sweep", str(scenario), "--scheduler", "tcp://127.0.0.1:9", "--out", str(tmp_path / "o")]
    )
    assert code == 2
    assert "--scheduler" in one_line_error(capsys)
    assert not (tmp_path / "o").exists()


def test_seeds_without_noise_warn(tmp_path, capsys):
    scenario = write_scenario(tmp_path, SMALL_SCENARIO)
    out = tmp_path / "o"
    assert main(["sweep", str(scenario), "--seeds", "2", "--out", str(out), "--workers", "1"]) == 0
    assert "every seed gives the same rollout" in capsys.readouterr().err


def test_the_flaky_mutation_that_random_search_found_is_refused_in_one_line():
    """obstacle_line with switching.distance set to 2**52: before the magnitude bound it passed
    the schema and failed the switching rule's own check with a ValueError (1 run in 9)."""
    data = tomllib.loads(builtin_text()["obstacle_line"])
    data["switching"]["distance"] = 4503599627370496.0
    with pytest.raises(ScenarioError, match=r"switching\.\w+: must lie within"):
        loads_scenario(toml_dump(data), "obstacle_line.toml")

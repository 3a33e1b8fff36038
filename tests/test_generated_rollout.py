"""The compiled engine: equal to CasADi's VM bit for bit, built once per cache and never per
formation or phase, safe to build concurrently, and a VM fallback without a compiler."""

import ctypes
import json
import os
import re
import threading
import time
from pathlib import Path

import numpy as np
import pytest

from formation.control import (
    Disc,
    Follower,
    Formation,
    LLaw,
    LObstacleLaw,
    LPsiLaw,
    SegmentMotion,
    Simulator,
)
from formation.control.engine.binding import CompiledEngine
from formation.control.engine.compiler import CompilerError, build_shared
from formation.control.engine.kernels import KernelSet
from formation.control.engine.source import LIBRARY, UNITS, engine_sources
from formation.scenarios import load_scenario, run

MOTION = SegmentMotion(((2.0, 1.0, 0.0), (2.0, 1.0, 0.6), (2.0, 0.7, -0.4)))

FORMATIONS = {
    "chain": (
        Formation(
            "A",
            (
                Follower("B", LPsiLaw("A", 1.0, 2.6)),
                Follower("C", LPsiLaw("B", 0.8, -2.8), (1.0, 3.0)),
            ),
            0.15,
            v_max=1.4,
            w_max=3.0,
        ),
        [[0, 0, 0], [-1.0, 0.5, 0.2], [-1.8, 0.2, -0.3]],
    ),
    "diamond": (
        Formation(
            "R1",
            (
                Follower("R2", LPsiLaw("R1", 1.0, 2.4)),
                Follower("R3", LPsiLaw("R1", 1.0, -2.4)),
                Follower("R4", LLaw(("R2", "R3"), (1.0, 1.0))),
            ),
            0.1,
        ),
        [[0, 0, 0], [-1.0, 0.9, 0.3], [-0.8, -0.6, -0.2], [-1.8, 0.1, 0.1]],
    ),
    "obstacle": (
        Formation("L", (Follower("F", LObstacleLaw("L", Disc((0.5, -1.5), 0.5), 1.0, 0.4)),), 0.1),
        [[0, 0, 0], [-0.5, -0.9, 0.0]],
    ),
}


@pytest.mark.parametrize("name", FORMATIONS)
def test_c_rollout_equals_the_vm(name):
    formation, start = FORMATIONS[name]
    c = Simulator(formation, backend="c")
    vm = Simulator(formation, backend="casadi")
    assert (c.backend, vm.backend) == ("c", "casadi")
    a = c.run(MOTION, start, 0.005, 600)
    b = vm.run(MOTION, start, 0.005, 600)
    for name in ("pose", "control", "mode", "obstacle"):
        np.testing.assert_array_equal(getattr(a, name), getattr(b, name), err_msg=name)
    np.testing.assert_array_equal(a.sin_gap, b.sin_gap)


def test_c_rollout_with_shapes_changing_in_time():
    formation, start = FORMATIONS["diamond"]
    wanted = np.tile([f.law.desired for f in formation.followers], (600, 1, 1))
    wanted[300:, 2, 1] = 1.3
    a = Simulator(formation, backend="c").run(MOTION, start, 0.01, 600, wanted)
    b = Simulator(formation, backend="casadi").run(MOTION, start, 0.01, 600, wanted)
    np.testing.assert_array_equal(a.pose, b.pose)
    assert np.abs(a.pose - Simulator(formation).run(MOTION, start, 0.01, 600).pose).max() > 0.01


def test_the_engine_compiles_once_per_cache_and_never_per_formation(tmp_path, monkeypatch):
    monkeypatch.setenv("FORMATION_CACHE", str(tmp_path))
    first = Simulator(FORMATIONS["chain"][0], backend="c")
    assert first.engine is not None and first.engine.build.compiled
    assert first.compile_time_s > 0
    for name, (formation, start) in FORMATIONS.items():
        again = Simulator(formation, backend="c")
        assert again.engine is first.engine and again.compile_time_s == 0.0, name
        assert again.run(MOTION, start, 0.01, 50).pose.shape == (51, len(start), 3)
    (folder,) = tmp_path.iterdir()
    manifest = json.loads((folder / "manifest.json").read_text())
    assert sorted(p.name for p in folder.iterdir()) == sorted(
        [*engine_sources(), manifest["library"], "manifest.json"]
    )
    assert re.fullmatch(rf"{LIBRARY}-[0-9a-f]{{12}}\.so", manifest["library"])
    assert manifest["hash"] == folder.name
    assert not CompiledEngine().build.compiled  # another process finds it in the cache


def _engine_builds(cache: Path) -> list[Path]:
    """The engine's entries of a compile cache (the planner keeps its NLP's there too)."""
    manifests = (folder / "manifest.json" for folder in cache.iterdir())
    return sorted(
        m.parent
        for m in manifests
        if m.is_file() and json.loads(m.read_text())["library"].startswith(f"{LIBRARY}-")
    )


def test_phases_and_faults_compile_nothing(tmp_path, monkeypatch):
    monkeypatch.setenv("FORMATION_CACHE", str(tmp_path))
    Simulator(FORMATIONS["chain"][0], backend="c")
    before = _engine_builds(tmp_path)
    assert len(before) == 1
    result = run(load_scenario("corridor"))
    assert len(result.phases) > 3
    assert result.summary.simulate.compile_time_s == 0.0
    assert _engine_builds(tmp_path) == before


def test_engine_source_is_deterministic_and_prefixed():
    units = engine_sources()
    assert units == engine_sources()
    assert len(units) == UNITS + 1
    text = "\n".join(units.values())
    exported = [
        line.split("(")[0].split()[-1].lstrip("*")
        for line in text.splitlines()
        if line.startswith("CASADI_SYMBOL_EXPORT")
    ]
    assert exported and all(name.startswith("formation_") for name in exported)
    for k in range(UNITS):  # each unit's internal helpers have names of their own
        assert f"CASADI_PREFIX(ID) formation_{k}_" in units[f"{LIBRARY}_kernels_{k}.c"]


def test_the_stage_kernels_are_the_drivers_own():
    """The exact path's kernels are defined static in the driver's unit (gcc may inline
    each into its one call), and in no other unit."""
    units = engine_sources()
    kernels = KernelSet()
    driver = units.pop(f"{LIBRARY}.c")
    for f in (*kernels.stages, *kernels.deciders):
        definition = f"CASADI_SYMBOL_EXPORT int {f.name()}("
        assert definition in driver
        assert not any(definition in unit for unit in units.values())
    assert "#define CASADI_SYMBOL_EXPORT static" in driver


def test_concurrent_builds_share_one_library(tmp_path, monkeypatch):
    monkeypatch.setenv("FORMATION_CACHE", str(tmp_path))
    source = "double formation_twice(double x) { return 2 * x; }\n"
    builds = []
    threads = [
        threading.Thread(target=lambda: builds.append(build_shared(source, "t"))) for _ in range(4)
    ]
    for t in threads:
        t.start()
    for t in threads:
        t.join()
    assert len(builds) == 4 and len({b.path for b in builds}) == 1
    (folder,) = tmp_path.iterdir()
    assert not [p for p in folder.iterdir() if p.name.endswith(".tmp")]
    import ctypes

    library = ctypes.CDLL(str(builds[0].path))
    library.formation_twice.restype = ctypes.c_double
    library.formation_twice.argtypes = [ctypes.c_double]
    assert library.formation_twice(1.5) == 3.0


def test_without_a_compiler_auto_falls_back_to_the_vm(tmp_path, monkeypatch):
    monkeypatch.setenv("FORMATION_CACHE", str(tmp_path))
    monkeypatch.setenv("CC", "/nonexistent/cc")
    formation, _ = FORMATIONS["chain"]
    simulator = Simulator(formation)
    assert simulator.backend == "casadi" and "no C compiler" in simulator.fallback
    with pytest.raises(CompilerError):
        Simulator(formation, backend="c")
    result = run(load_scenario("lines_and_arcs"))
    assert result.summary.simulate.backend == "casadi"
    assert result.summary.simulate.compile_time_s == 0.0


def test_a_broken_compiler_is_a_compiler_error(tmp_path, monkeypatch):
    monkeypatch.setenv("FORMATION_CACHE", str(tmp_path))
    monkeypatch.setenv("CC", "false")
    with pytest.raises(CompilerError, match="failed"):
        build_shared("int formation_x;\n", "x")


def test_a_compiler_that_writes_nothing_is_a_compiler_error(tmp_path, monkeypatch):
    """``CC=true`` exits 0 and builds nothing: a FileNotFoundError (exit 1) before."""
    monkeypatch.setenv("FORMATION_CACHE", str(tmp_path))
    monkeypatch.setenv("CC", "true")
    with pytest.raises(CompilerError, match=r"wrote no x library"):
        build_shared("int formation_x;\n", "x")


def test_a_full_cache_is_a_compiler_error(tmp_path, monkeypatch):
    """A compile cache with no room left: ENOSPC (exit 1) before; now the VM runs."""
    import errno
    from pathlib import Path

    monkeypatch.setenv("FORMATION_CACHE", str(tmp_path))

    def full(self, *args, **kwargs):
        raise OSError(errno.ENOSPC, "No space left on device")

    monkeypatch.setattr(Path, "write_text", full)
    with pytest.raises(CompilerError, match="No space left"):
        build_shared("int formation_y;\n", "y")
    assert not any(tmp_path.iterdir())  # the private build folder is gone too


def _gone(pid: int) -> bool:
    try:
        state = Path(f"/proc/{pid}/stat").read_text().rsplit(")", 1)[1].split()[0]
    except OSError:
        return True
    return state in ("Z", "X")


def test_an_interrupted_compile_leaves_no_compiler_behind(tmp_path, monkeypatch):
    """Ctrl-C during a build killed gcc's driver but left cc1 running, orphaned; and with
    translation units compiled in parallel, every compiler running is killed."""
    import signal

    from formation.control.engine.compiler import _run_compilers

    script = tmp_path / "cc"
    script.write_text(f"#!/bin/sh\nsleep 60 &\necho $! > {tmp_path}/grandchild-$1\nwait\n")
    script.chmod(0o755)

    def interrupt(signum, frame):
        raise KeyboardInterrupt

    previous = signal.signal(signal.SIGALRM, interrupt)
    signal.setitimer(signal.ITIMER_REAL, 0.5)
    try:
        with pytest.raises(KeyboardInterrupt):
            _run_compilers([[str(script), "a"], [str(script), "b"]], tmp_path)
    finally:
        signal.setitimer(signal.ITIMER_REAL, 0)
        signal.signal(signal.SIGALRM, previous)
    pids = [int(marker.read_text()) for marker in tmp_path.glob("grandchild-*")]
    assert len(pids) == min(2, len(os.sched_getaffinity(0)))
    for _ in range(50):
        if all(map(_gone, pids)):
            break
        time.sleep(0.05)
    assert all(map(_gone, pids))


def test_translation_units_are_compiled_apart_and_linked(tmp_path, monkeypatch):
    monkeypatch.setenv("FORMATION_CACHE", str(tmp_path))
    units = {
        "t_twice.c": "double formation_twice(double x) { return 2 * x; }\n",
        "t.c": "double formation_twice(double);\n"
        "double formation_four(double x) { return formation_twice(formation_twice(x)); }\n",
    }
    build = build_shared(units, "t", symbols=("formation_four",))
    four = ctypes.CDLL(str(build.path)).formation_four
    four.argtypes, four.restype = [ctypes.c_double], ctypes.c_double
    assert four(1.5) == 6.0
    assert sorted(p.name for p in build.path.parent.glob("*.[co]")) == sorted(units)
    assert not build_shared(units, "t", symbols=("formation_four",)).compiled
    broken = {**units, "t_twice.c": "double formation_twice(double x) { return 2 * ; }\n"}
    with pytest.raises(CompilerError, match=r"compiling t_twice\.c failed"):
        build_shared(broken, "t")


@pytest.mark.parametrize("files", [{}, {"../t.c": ""}, {"t.c": "", "t.h.c": "", "t.h": ""}])
def test_translation_units_are_plain_distinct_names(tmp_path, monkeypatch, files):
    monkeypatch.setenv("FORMATION_CACHE", str(tmp_path))
    with pytest.raises(ValueError, match="plain"):
        build_shared(files, "t")
    assert not any(tmp_path.iterdir())


def test_the_leftovers_of_dead_builds_are_cleaned_by_the_next(tmp_path, monkeypatch):
    """A run killed mid-build left ``.build-*`` and ``.corrupt-*`` folders for good."""
    import subprocess
    import sys

    monkeypatch.setenv("FORMATION_CACHE", str(tmp_path))
    dead = subprocess.Popen([sys.executable, "-c", "pass"])
    dead.wait()
    for what in ("build", "corrupt"):
        (tmp_path / f".{what}-abc-{dead.pid}-0123456789ab").mkdir()
    mine = tmp_path / f".build-abc-{os.getpid()}-0123456789ab"  # a live run's: kept
    mine.mkdir()
    build_shared("int formation_z;\n", "z")
    assert sorted(p.name for p in tmp_path.iterdir() if p.name.startswith(".")) == [mine.name]

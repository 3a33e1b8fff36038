"""The generated-C rollout: equal to CasADi's VM, cached, safe to build concurrently, and a
VM fallback without a compiler."""

import json
import threading

import numpy as np
import pytest
from formation.control import (
    ClosedLoop,
    Disc,
    Follower,
    Formation,
    LLaw,
    LObstacleLaw,
    LPsiLaw,
    SegmentMotion,
    Simulator,
)
from formation.control.engine.compiler import CompilerError, build_shared
from formation.control.engine.crollout import LIBRARY, rollout_source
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
    scale = np.abs(b.pose).max()
    assert np.abs(a.pose - b.pose).max() <= 1e-12 * scale
    assert np.abs(a.control - b.control).max() <= 1e-12 * max(1.0, np.abs(b.control).max())
    np.testing.assert_array_equal(np.isnan(a.sin_gap), np.isnan(b.sin_gap))
    np.testing.assert_allclose(a.sin_gap, b.sin_gap, rtol=0, atol=1e-12)


def test_c_rollout_with_shapes_changing_in_time():
    formation, start = FORMATIONS["diamond"]
    wanted = np.tile(ClosedLoop(formation).desired(), (600, 1, 1))
    wanted[300:, 2, 1] = 1.3
    a = Simulator(formation, backend="c").run(MOTION, start, 0.01, 600, wanted)
    b = Simulator(formation, backend="casadi").run(MOTION, start, 0.01, 600, wanted)
    assert np.abs(a.pose - b.pose).max() <= 1e-12 * np.abs(b.pose).max()


def test_second_build_compiles_nothing(tmp_path, monkeypatch):
    monkeypatch.setenv("FORMATION_CACHE", str(tmp_path))
    formation, start = FORMATIONS["chain"]
    first = Simulator(formation, backend="c")
    second = Simulator(formation, backend="c")
    assert first.compiled is not None and second.compiled is not None
    assert first.compiled.build.compiled and first.compile_time_s > 0
    assert not second.compiled.build.compiled and second.compile_time_s == 0.0
    (folder,) = tmp_path.iterdir()
    assert sorted(p.name for p in folder.iterdir()) == [
        f"{LIBRARY}.c",
        f"{LIBRARY}.so",
        "manifest.json",
    ]
    manifest = json.loads((folder / "manifest.json").read_text())
    assert manifest["hash"] == folder.name
    np.testing.assert_array_equal(
        first.run(MOTION, start, 0.01, 50).pose, second.run(MOTION, start, 0.01, 50).pose
    )


def test_generated_source_is_deterministic_and_prefixed():
    loop = ClosedLoop(FORMATIONS["diamond"][0])
    again = ClosedLoop(FORMATIONS["diamond"][0])
    text = rollout_source(loop.step, loop.controls)
    assert text == rollout_source(again.step, again.controls)
    exported = [
        line.split("(")[0].split()[-1].lstrip("*")
        for line in text.splitlines()
        if line.startswith("CASADI_SYMBOL_EXPORT")
    ]
    assert exported and all(name.startswith("formation_") for name in exported)
    assert "CASADI_PREFIX(ID) formation_" in text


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

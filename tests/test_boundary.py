"""The C boundary checks itself: both backends refuse the same bad input with the same
ValueError before any C runs, the driver refuses a problem whose sizes disagree (named status
codes), the build asserts the kernels' table sizes and the NULL-check patch, and the library
exports its entry points only. An AddressSanitizer build runs the rollout tests clean."""

import ctypes
import os
import re
import shutil
import subprocess
import sys
from pathlib import Path

import casadi as ca
import numpy as np
import pytest

from formation.control import Follower, Formation, LLaw, LPsiLaw, SegmentMotion, Simulator
from formation.control.engine import binding, source
from formation.control.engine.boundary import EngineStatus
from formation.control.engine.compiler import CompilerError
from formation.control.engine.settings import LoopSettings
from formation.control.laws.sensing import Sensing

TRIO = Formation(
    "R1",
    (
        Follower("R2", LPsiLaw("R1", 1.0, 2.4)),
        Follower("R3", LPsiLaw("R1", 1.0, -2.4)),
        Follower("R4", LLaw(("R2", "R3"), (1.0, 1.0))),
    ),
    d=0.1,
)
START = [[0, 0, 0], [-1.0, 0.9, 0.3], [-0.8, -0.6, -0.2], [-1.8, 0.1, 0.1]]
MOTION = SegmentMotion(((2.0, 1.0, 0.2),))
SAMPLED = LoopSettings(sensing=Sensing(noise_l=0.01, delay=2, seed=3))
ROOT = Path(__file__).parent.parent

BAD = {
    "three desired rows for 200 steps": dict(desired=np.ones((3, 3, 2)), steps=200),
    "no steps": dict(steps=0),
    "negative steps": dict(steps=-5),
    "a zero step": dict(dt=0.0),
    "a NaN step": dict(dt=float("nan")),
    "desired for two followers": dict(desired=np.ones((2, 2))),
    "a start for three robots": dict(initial=START[:3]),
    "obstacles of five numbers": dict(obstacles=np.zeros((1, 5))),
}


def _refusal(backend: str, settings: LoopSettings, case: dict) -> str:
    simulator = Simulator(TRIO, settings, backend=backend)
    args = dict(initial=START, dt=0.01, steps=20) | case
    with pytest.raises(ValueError) as refused:
        simulator.run(MOTION, args.pop("initial"), args.pop("dt"), args.pop("steps"), **args)
    return str(refused.value)


@pytest.mark.parametrize("settings", [LoopSettings(), SAMPLED], ids=["exact", "sampled"])
@pytest.mark.parametrize("case", list(BAD), ids=list(BAD))
def test_both_backends_refuse_bad_input_with_the_same_error(case, settings):
    on_c = _refusal("c", settings, BAD[case])
    assert on_c == _refusal("casadi", settings, BAD[case])


def _engine_without_python_checks(monkeypatch: pytest.MonkeyPatch) -> binding.CompiledEngine:
    monkeypatch.setattr(binding, "check_rollout", lambda *a, **k: None)
    engine = Simulator(TRIO, backend="c").engine
    assert engine is not None
    return engine


def test_the_driver_refuses_what_python_would_have_refused(monkeypatch):
    engine = _engine_without_python_checks(monkeypatch)
    data = Simulator(TRIO, backend="casadi").data
    pose0, laws = np.array(START, float), np.ones((3, 4))
    lead = np.tile([1.0, 0.2], (200, 3))
    cases = {
        EngineStatus.COUNT: (pose0, lead[:0], laws, np.zeros((0, 6)), 0.01),
        EngineStatus.STEP: (pose0, lead, laws, np.zeros((0, 6)), 0.0),
        EngineStatus.ROWS: (pose0, lead, np.ones((3, 3, 4)), np.zeros((0, 6)), 0.01),
    }
    for status, args in cases.items():
        with pytest.raises(RuntimeError, match=re.escape(status.why)):
            engine.run(data, *args)
    bad_leader = data.leaders.copy()
    bad_leader[2, 0] = 99
    with pytest.raises(RuntimeError, match=re.escape(EngineStatus.INDEX.why)):
        engine.run(_replace(data, leaders=bad_leader), pose0, lead, laws, np.zeros((0, 6)), 0.01)


def _replace(data, **fields):
    import dataclasses

    return dataclasses.replace(data, **fields)


def test_the_driver_refuses_a_problem_struct_of_another_layout(monkeypatch):
    engine = _engine_without_python_checks(monkeypatch)
    fields = [(n, t) for n, t in binding._Problem._fields_ if n != "noise_rows"]
    shorter = type("Shorter", (ctypes.Structure,), {"_fields_": fields})
    problem = shorter(ctypes.sizeof(shorter))
    outputs = binding._Outputs()
    run = engine._exact
    run.argtypes = [ctypes.c_void_p, ctypes.c_void_p]
    status = run(ctypes.addressof(problem), ctypes.addressof(outputs))
    assert status == EngineStatus.SIZE


def test_the_build_refuses_kernels_whose_table_sizes_differ():
    x = ca.SX.sym("x")
    eleven = ca.Function("eleven", [x] * 1 + [ca.SX.sym(f"a{i}") for i in range(10)], [x] * 5)

    class Kernels:
        followers = (eleven,)

    with pytest.raises(RuntimeError, match="the driver's table has 12 and 5"):
        source.check_kernel_sizes(Kernels())  # type: ignore[arg-type]


def _casadi_output() -> str:
    x = ca.SX.sym("x", 2)
    f = ca.Function("formation_probe", [x], [x[0] * x[1]])
    generator = ca.CodeGenerator("probe.c", {"with_header": False})
    generator.add(f)
    return str(generator.dump())


def test_an_altered_casadi_output_fails_the_patch_as_a_compiler_error():
    written = _casadi_output()
    assert "arg[0]? arg[0][1] : 0" in written
    assert "arg[0]?" not in source.strip_input_checks(written)
    altered = written.replace("arg[0]? arg[0][1] : 0", "arg[0] ? arg[0][1] : 0")
    with pytest.raises(CompilerError, match=r"NULL checks changed form \(1 replaced\)"):
        source.strip_input_checks(altered)
    with pytest.raises(source.PatchError, match=r"\(0 replaced\)"):
        source.strip_input_checks(altered.replace("arg[0]? arg[0][0] : 0", "arg[0][0]"))


def test_an_output_the_patch_does_not_fit_is_used_as_casadi_wrote_it(monkeypatch):
    altered = _casadi_output().replace("arg[0]? arg[0][1] : 0", "arg[0] ? arg[0][1] : 0")
    monkeypatch.setattr(ca.CodeGenerator, "dump", lambda self: altered)
    with pytest.warns(source.PatchWarning, match="changed form"):
        kept = source.generated_kernels(source.KernelSet())
    assert kept.endswith(altered + "\n") and "arg[0] ? arg[0][1] : 0" in kept


def test_the_library_exports_its_entry_points_only():
    nm = shutil.which("nm")
    if nm is None:
        pytest.skip("no nm on PATH")
    engine = Simulator(TRIO, backend="c").engine
    assert engine is not None
    listed = subprocess.run(
        [nm, "-D", "--defined-only", str(engine.build.path)], capture_output=True, text=True
    )
    exported = {line.split()[-1] for line in listed.stdout.splitlines() if " T " in line}
    assert exported == set(source.SYMBOLS)


def _libasan() -> str | None:
    cc = shutil.which(os.environ.get("CC", "cc"))
    if cc is None:
        return None
    found = subprocess.run([cc, "-print-file-name=libasan.so"], capture_output=True, text=True)
    path = found.stdout.strip()
    return path if os.path.isabs(path) and os.path.exists(path) else None


@pytest.mark.xdist_group("processes")  # beside the sweeps' clusters, not at the same time
def test_the_rollout_tests_run_clean_under_address_and_undefined_sanitizers(tmp_path):
    libasan = _libasan()
    if libasan is None:
        pytest.skip("the C compiler has no AddressSanitizer runtime (libasan.so)")
    env = os.environ | {
        "LD_PRELOAD": libasan,
        "ASAN_OPTIONS": "detect_leaks=0:abort_on_error=0:exitcode=86",
        "UBSAN_OPTIONS": "halt_on_error=1:print_stacktrace=1:exitcode=87",
        "FORMATION_ENGINE_CFLAGS": "-O0 -g -fsanitize=address,undefined "
        "-fno-sanitize-recover=all -fno-omit-frame-pointer",
    }
    tests = [
        "tests/test_rollout.py",
        "tests/test_drivable.py",
        "tests/test_boundary.py::test_both_backends_refuse_bad_input_with_the_same_error",
    ]
    done = subprocess.run(
        [sys.executable, "-m", "pytest", "-q", "-n", "0", "-o", f"cache_dir={tmp_path}", *tests],
        cwd=ROOT,
        env=env,
        capture_output=True,
        text=True,
        timeout=840,
    )
    assert "Sanitizer" not in done.stderr + done.stdout, done.stderr[-3000:]
    assert done.returncode == 0, done.stdout[-3000:] + done.stderr[-3000:]
    built = list(tmp_path.rglob("formation_engine-*.so"))
    assert built and b"__asan_" in built[0].read_bytes()


def _definitions_reformed(written: str) -> str:
    """``written`` with every definition's brace on a line of its own (a form the mark misses)."""
    return re.sub(r"\) ?\{$", ")\n{", written, flags=re.M)


def test_a_definition_the_unused_mark_misses_fails_it_as_a_compiler_error():
    written = _casadi_output()
    assert "(void)iw;" in source.mark_unused(written, ["formation_probe"])
    with pytest.raises(CompilerError, match=r"formation_probe not marked"):
        source.mark_unused(_definitions_reformed(written), ["formation_probe"])


def _strict(folder, text: str) -> subprocess.CompletedProcess[str]:
    (folder / "kernels.c").write_text(text)
    flags = ["-std=c99", "-Wall", "-Wextra", "-Wpedantic", "-Werror", "-c", "kernels.c"]
    return subprocess.run(["cc", *flags], cwd=folder, capture_output=True, text=True)


def test_kernels_the_mark_misses_are_kept_unmarked_and_still_build_strictly(tmp_path):
    reformed = _definitions_reformed(_casadi_output())
    assert _strict(tmp_path, reformed).returncode != 0
    with pytest.warns(source.PatchWarning, match="changed form"):
        kept = source.unused_marked(reformed, ["formation_probe"])
    assert reformed.rstrip("\n") in kept and "(void)iw;" not in kept
    assert _strict(tmp_path, kept).returncode == 0, _strict(tmp_path, kept).stderr
    marked = source.unused_marked(_casadi_output(), ["formation_probe"])
    assert "(void)iw;" in marked and _strict(tmp_path, marked).returncode == 0

"""The embeddable C laws, compiled with gcc -std=c99 -Wall -Werror and linked into a C test
program, against the CasADi functions and the independent NumPy transcription of eqs. (3)
and (7); the C strings generated code writes, and the Cortex-M4F start-up, as strictly."""

import re
import shutil
import subprocess
from importlib import resources

import numpy as np
import pytest
import reference

from formation.control.engine.c_literal import c_string
from formation.control.engine.template import template_text
from formation.control.laws.ll import ll_function
from formation.control.laws.lpsi import lpsi_function
from formation.scenarios.cli import main

CC = shutil.which("gcc")
pytestmark = pytest.mark.skipif(CC is None, reason="needs gcc")
STRICT = ("-std=c99", "-Wall", "-Wextra", "-Wpedantic", "-Werror")
"""How embedded engineers build: every warning an error."""

DRIVER = r"""
#include <stdio.h>
#include "formation_laws.h"

int main(void) {
  int n, kind, i, k;
  casadi_int iw[64];
  casadi_real w[1024], in[18], out[3];
  const casadi_real* arg[7];
  casadi_real* res[2] = {out, out + 2};
  static const int sizes[2][7] = {{3, 3, 2, 2, 3, 0, 0}, {3, 3, 2, 3, 2, 2, 3}};
  if (scanf("%d", &n) != 1) return 1;
  for (k = 0; k < n; ++k) {
    int offset = 0, inputs;
    double value;
    if (scanf("%d", &kind) != 1) return 1;
    inputs = kind == 0 ? 5 : 7;
    for (i = 0; i < inputs; ++i) { arg[i] = in + offset; offset += sizes[kind][i]; }
    for (i = 0; i < offset; ++i) { if (scanf("%lf", &value) != 1) return 1; in[i] = value; }
    if (kind == 0 ? formation_lpsi(arg, res, iw, w, 0) : formation_ll(arg, res, iw, w, 0))
      return 2;
    if (kind == 0) printf("%.17g %.17g\n", (double)out[0], (double)out[1]);
    else printf("%.17g %.17g %.17g\n", (double)out[0], (double)out[1], (double)out[2]);
  }
  return 0;
}
"""


def _build(tmp_path, real_flag):
    out = tmp_path / "laws"
    args = ["codegen", "--out", str(out)] + (["--float"] if real_flag else [])
    assert main(args) == 0
    (out / "driver.c").write_text(DRIVER)
    exe = out / "driver"
    subprocess.run(
        [
            CC,
            *STRICT,
            "-O2",
            "-o",
            str(exe),
            "driver.c",
            "formation_laws.c",
            "-lm",
        ],
        cwd=out,
        check=True,
    )
    return out, exe


def _cases(count, seed=3):
    rng = np.random.default_rng(seed)
    cases = []
    for i in range(count):
        pose = np.array([*rng.uniform(-3, 3, 2), rng.uniform(-np.pi, np.pi)])
        lead1 = np.array([*rng.uniform(-3, 3, 2), rng.uniform(-np.pi, np.pi)])
        lead2 = np.array([*rng.uniform(-3, 3, 2), rng.uniform(-np.pi, np.pi)])
        vel1, vel2 = rng.normal(size=2), rng.normal(size=2)
        params = np.array([rng.uniform(0.05, 0.5), *rng.uniform(0.2, 5, 2)])
        if i % 2 == 0:
            desired = np.array([rng.uniform(0.5, 3), rng.uniform(-np.pi, np.pi)])
            cases.append((0, [pose, lead1, vel1, desired, params]))
        else:
            desired = rng.uniform(0.5, 3, 2)
            cases.append((1, [pose, lead1, vel1, lead2, vel2, desired, params]))
    return cases


def _run_c(exe, cases):
    lines = [str(len(cases))]
    for kind, inputs in cases:
        lines.append(" ".join([str(kind), *(f"{x:.17g}" for a in inputs for x in a)]))
    done = subprocess.run(
        [str(exe)], input="\n".join(lines), capture_output=True, text=True, check=True
    )
    return [np.array([float(x) for x in line.split()]) for line in done.stdout.splitlines()]


def test_c_laws_equal_casadi_and_numpy(tmp_path):
    _, exe = _build(tmp_path, real_flag=False)
    cases = _cases(400)
    results = _run_c(exe, cases)
    lpsi, ll = lpsi_function(), ll_function()
    compared = 0
    for (kind, inputs), c in zip(cases, results, strict=True):
        if kind == 0:
            casadi = np.asarray(lpsi(*inputs)).ravel()
            pose, lead, vel, desired, (d, a1, a2) = inputs
            g = reference.shape(pose, lead, d)[2]
            paper = reference.lpsi_paper(pose, lead, vel[0], vel[1], *desired, d, a1, a2)
            defined = abs(np.cos(g)) > 0.05
        else:
            u, gap = ll(*inputs)
            casadi = np.array([*np.asarray(u).ravel(), float(gap)])
            pose, p1, v1, p2, v2, desired, (d, a1, a2) = inputs
            g1, g2 = reference.shape(pose, p1, d)[2], reference.shape(pose, p2, d)[2]
            paper = reference.ll_paper(pose, p1, v1, p2, v2, *desired, d, a1, a2)
            paper = np.array([*paper, np.sin(g1 - g2)])
            defined = abs(np.cos(g1)) > 0.05 and abs(np.sin(g1 - g2)) > 0.05
        scale = np.abs(casadi).max()
        assert np.abs(c - casadi).max() <= 1e-12 * scale
        if defined:
            assert np.abs(c - paper).max() <= 1e-12 * scale
            compared += 1
    assert compared > 300


def test_float_build_agrees_to_single_precision(tmp_path):
    out, exe = _build(tmp_path, real_flag=True)
    assert "#define casadi_real float" in (out / "formation_laws.c").read_text()
    cases = _cases(100, seed=5)
    lpsi = lpsi_function()
    for (kind, inputs), c in zip(cases, _run_c(exe, cases), strict=True):
        if kind == 0:
            casadi = np.asarray(lpsi(*inputs)).ravel()
            assert np.abs(c - casadi).max() <= 1e-4 * max(1.0, np.abs(casadi).max())


def test_example_builds_and_runs_with_its_makefile(tmp_path):
    if shutil.which("make") is None:
        pytest.skip("needs make")
    out, _ = _build(tmp_path, real_flag=False)
    subprocess.run(
        ["make", f"CFLAGS={' '.join(STRICT)} -O2"], cwd=out, check=True, capture_output=True
    )
    done = subprocess.run([str(out / "example")], capture_output=True, text=True, check=True)
    assert done.stdout.startswith("l-psi: v = ")
    assert "sin(gamma1 - gamma2)" in done.stdout
    readme = (out / "README.md").read_text()
    for words in ("formation_lpsi", "formation_ll", "singular", "radians", "castor"):
        assert words in readme


HOSTILE = (
    'R2??/" };__attribute__((constructor)) static void x(void) {} //',
    "??=??(??)??<??>??!??-??'??/",
    'a "quoted" name',
    "back\\slash\\",
    "line\nbreak\r\n",
    "*/ /* a comment //",
    "R2,9,9",
    "tab\there",
    "\\x41\\101?7",
    "ünïcödé ✓",
    "%s%n%d",
    "",
)
"""Texts that end, extend or change a naive C string literal (``??/`` is a backslash under
-std=c99's trigraphs)."""

ROUND_TRIP = r"""
#include <stdio.h>
static const char* const texts[] = {
%s
};
int main(void) {
  unsigned k;
  const char* p;
  for (k = 0; k < sizeof texts / sizeof texts[0]; ++k) {
    for (p = texts[k]; *p; ++p) printf("%%02x", (unsigned)(unsigned char)*p);
    printf("\n");
  }
  return 0;
}
"""


def test_c_strings_of_hostile_text_compile_strictly_and_round_trip(tmp_path):
    (tmp_path / "texts.c").write_text(ROUND_TRIP % ",\n".join(c_string(t) for t in HOSTILE))
    subprocess.run([CC, *STRICT, "-Wtrigraphs", "-o", "texts", "texts.c"], cwd=tmp_path, check=True)
    done = subprocess.run(["./texts"], cwd=tmp_path, capture_output=True, text=True, check=True)
    got = [bytes.fromhex(line).decode() for line in done.stdout.split("\n")[:-1]]
    assert got == list(HOSTILE)


def test_a_c_string_is_plain_characters_and_octal_escapes_only():
    for text in HOSTILE:
        assert re.fullmatch(r'"(?:[A-Za-z0-9 _.+-]|\\[0-7]{3})*"', c_string(text)), text
    with pytest.raises(ValueError, match="NUL"):
        c_string("a\0b")


def test_make_arm_compiles_the_start_up_without_a_warning(tmp_path):
    """The Cortex-M4F start-up with `make arm`'s flags, every warning an error (its stack paint
    once indexed below the linker's ``__stack_top``: -Warray-bounds)."""
    if shutil.which("arm-none-eabi-gcc") is None:
        pytest.skip("needs arm-none-eabi-gcc")
    makefile = template_text("Makefile.in")
    flags = next(x for x in makefile.splitlines() if x.startswith("ARM_FLAGS = ")).split()[2:]
    source = resources.files("formation.control.engine").joinpath("startup_m4.c").read_text()
    (tmp_path / "startup_m4.c").write_text(source)
    compile_ = ["arm-none-eabi-gcc", *flags, "-Wpedantic", "-Werror", "-c", "startup_m4.c"]
    done = subprocess.run(compile_, cwd=tmp_path, capture_output=True, text=True)
    assert done.returncode == 0 and not done.stderr, done.stderr

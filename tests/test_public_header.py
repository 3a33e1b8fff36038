"""The exported header's structures are rendered from their declaration
(formation.control.interface.public): every declared field is in the header in its place, a
field added to the declaration reaches the header, and the header compiles strictly in C and
holds no CasADi type in its structures."""

import dataclasses
import re
import subprocess

import pytest

from formation.control.engine import export
from formation.control.interface import public, structs
from formation.control.laws.follower import configs

STRICT = ["-std=c99", "-Wall", "-Wextra", "-Wpedantic", "-Werror", "-fsyntax-only"]


@pytest.fixture(scope="module")
def kernels():
    return export.ExportedKernels(chosen=configs()[:1])


def _bodies(header):
    found = re.findall(r"typedef struct \{\n(.*?)\n\} (\w+);", header, flags=re.S)
    return {name: body for body, name in found}


def _declared(body):
    rows = [line.split("/*")[0].strip() for line in body.splitlines()]
    return [row for row in rows if row and not row.startswith("*")]


def test_every_declared_field_is_in_the_header_in_its_place(kernels):
    bodies = _bodies(export.controller_header(kernels))
    assert set(bodies) == {s.name for s in public.PUBLIC_STRUCTS}
    for struct in public.PUBLIC_STRUCTS:
        assert _declared(bodies[struct.name]) == [f.declaration() for f in struct.fields]
        assert "casadi" not in bodies[struct.name] and "scratch" not in bodies[struct.name]


def test_a_field_added_to_the_declaration_reaches_the_header(kernels, monkeypatch, tmp_path):
    added = structs.Field("added", structs.Scalar.REAL, "a probe's field", shape=("2",))
    state = dataclasses.replace(public.STATE, fields=(*public.STATE.fields, added))
    monkeypatch.setattr(export, "PUBLIC_STRUCTS", (public.FOLLOWER, state, public.MEASUREMENT))
    header = export.controller_header(kernels)
    assert _declared(_bodies(header)["formation_state"])[-1] == "formation_real added[2];"
    (tmp_path / export.HEADER).write_text(header)
    (tmp_path / "use.c").write_text(
        f'#include "{export.HEADER}"\n'
        "typedef char added_is_in[sizeof(((formation_state*)0)->added) == 2 * sizeof(double)"
        " ? 1 : -1];\n"
    )
    subprocess.run(["cc", *STRICT, "use.c"], cwd=tmp_path, check=True)


def test_the_header_keeps_its_guard_and_cxx_linkage(kernels):
    header = export.controller_header(kernels)
    assert header.count("#ifndef FORMATION_CONTROLLER_H") == 1
    assert 'extern "C" {' in header
    assert header.index('extern "C" {') < header.index("typedef struct {")
    assert "#define FORMATION_DECISIONS " in header

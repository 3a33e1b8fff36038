"""The C layout of the structures the driver shares with its ctypes bindings, as the compiler
lays them out: a probe program (``templates/layout_probe.c.in``) built from the driver's own
translation unit prints every field's offset and size, compared field by field with ctypes'."""

import ctypes
import subprocess
import tempfile
from collections.abc import Sequence
from dataclasses import dataclass
from pathlib import Path

from formation.control.engine.compiler import CompilerError, compiler
from formation.control.engine.kernels import KernelSet
from formation.control.engine.source import driver_unit
from formation.control.engine.template import render
from formation.control.interface.structs import ENGINE_STRUCTS, Struct


@dataclass(frozen=True)
class Field:
    """A field's ``offset`` and ``size`` (bytes) and, for a pointer, its target's size (0: not
    a pointer)."""

    offset: int
    size: int
    pointee: int


Layout = dict[str, Field]
"""A structure's fields by name; ``"-"`` is the whole structure (its size)."""


def _is_pointer(kind: type) -> bool:
    return issubclass(kind, ctypes._Pointer)


def _fields(structure: type[ctypes.Structure]) -> list[tuple[str, type]]:
    return [(row[0], row[1]) for row in structure._fields_]


def ctypes_layout(structure: type[ctypes.Structure]) -> Layout:
    """``structure``'s layout as ctypes lays it out."""
    found = {"-": Field(0, ctypes.sizeof(structure), 0)}
    for name, kind in _fields(structure):
        described = getattr(structure, name)
        target: type[ctypes._CData] | None = getattr(kind, "_type_", None)
        pointee = ctypes.sizeof(target) if _is_pointer(kind) and target is not None else 0
        found[name] = Field(int(described.offset), int(described.size), pointee)
    return found


def _rows(structs: dict[str, type[ctypes.Structure]]) -> str:
    rows = []
    for c_name, structure in structs.items():
        rows.append(f"  FORMATION_STRUCT({c_name});")
        for name, kind in _fields(structure):
            macro = "FORMATION_POINTER" if _is_pointer(kind) else "FORMATION_FIELD"
            rows.append(f"  {macro}({c_name}, {name});")
    return "\n".join(rows)


def probe_source(
    structs: dict[str, type[ctypes.Structure]],
    kernels: KernelSet,
    declared: Sequence[Struct] = ENGINE_STRUCTS,
) -> str:
    """The probe's C text for ``structs`` (C name: its ctypes mirror), the driver's structures
    rendered from ``declared``."""
    stubs = "\n".join(f"FORMATION_STUB({f.name()})" for f in kernels.engine())
    driver = driver_unit(kernels, declared)
    fields = {"DRIVER": driver, "STUBS": stubs, "ROWS": _rows(structs)}
    return str(render("layout_probe.c.in", fields))


def c_layouts(
    structs: dict[str, type[ctypes.Structure]],
    kernels: KernelSet | None = None,
    declared: Sequence[Struct] = ENGINE_STRUCTS,
) -> dict[str, Layout]:
    """The C layout of every structure of ``structs`` (by its C name), compiled and run with
    the driver's structures rendered from ``declared``; a field the C structure lacks fails
    the build (CompilerError)."""
    source = probe_source(structs, kernels or KernelSet(), declared)
    with tempfile.TemporaryDirectory() as folder:
        path, binary = Path(folder) / "probe.c", Path(folder) / "probe"
        path.write_text(source)
        built = subprocess.run(
            [*compiler(), "-std=c99", "-O0", "-o", str(binary), str(path), "-lm"],
            capture_output=True,
            text=True,
        )
        if built.returncode != 0:
            raise CompilerError(f"the layout probe does not build:\n{built.stderr[-4000:]}")
        ran = subprocess.run([str(binary)], capture_output=True, text=True, check=True)
    found: dict[str, Layout] = {name: {} for name in structs}
    for line in ran.stdout.splitlines():
        struct, name, offset, size, pointee = line.split()
        found[struct][name] = Field(int(offset), int(size), int(pointee))
    return found


def mismatches(structs: dict[str, type[ctypes.Structure]], c: dict[str, Layout]) -> list[str]:
    """Where ctypes and C disagree (empty: they agree on every field)."""
    wrong = []
    for c_name, structure in structs.items():
        mine = ctypes_layout(structure)
        for name, field in mine.items():
            if c[c_name].get(name) != field:
                wrong.append(f"{c_name}.{name}: ctypes {field}, C {c[c_name].get(name)}")
    return wrong

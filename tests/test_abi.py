"""The structures the driver shares with its ctypes bindings agree field by field with the C
(offsetof and sizeof of every field, and a pointer's target size), as a compiled probe prints
them; a reordered or retyped field is caught."""

import ctypes
import dataclasses

import numpy as np
import pytest

from formation.control.engine import binding
from formation.control.interface import structs
from formation.control.interface.abi import c_layouts, ctypes_layout, mismatches

SHARED = {"formation_problem": binding._Problem, "formation_outputs": binding._Outputs}


@pytest.fixture(scope="module")
def layouts():
    return c_layouts(SHARED)


def test_every_field_of_every_shared_structure_lies_where_ctypes_puts_it(layouts):
    assert mismatches(SHARED, layouts) == []
    for c_name, structure in SHARED.items():
        assert set(layouts[c_name]) == set(ctypes_layout(structure))


def _copy(structure, fields):
    return type(structure.__name__, (ctypes.Structure,), {"_fields_": fields})


def test_two_fields_of_one_size_swapped_in_a_copy_fail_the_check(layouts):
    fields = list(binding._Problem._fields_)
    a = [n for n, _ in fields].index("delay")
    b = [n for n, _ in fields].index("window")
    fields[a], fields[b] = fields[b], fields[a]
    swapped = {"formation_problem": _copy(binding._Problem, fields)}
    assert ctypes.sizeof(swapped["formation_problem"]) == ctypes.sizeof(binding._Problem)
    wrong = mismatches(swapped, layouts)
    assert len(wrong) == 2 and "delay" in wrong[0] + wrong[1]


def test_a_pointer_to_a_wider_integer_fails_the_check(layouts):
    wide = ctypes.POINTER(ctypes.c_int64)
    fields = [(n, wide if n == "mode" else t) for n, t in binding._Outputs._fields_]
    wrong = mismatches({"formation_outputs": _copy(binding._Outputs, fields)}, layouts)
    assert len(wrong) == 1 and wrong[0].startswith("formation_outputs.mode")


def test_the_codes_are_allocated_as_wide_as_the_c_writes_them(layouts):
    written = layouts["formation_outputs"]
    assert np.dtype(binding.CODE_DTYPE).itemsize == written["obstacle"].pointee
    for name in ("mode", "filtered"):
        assert np.dtype(binding.MODE_DTYPE).itemsize == written[name].pointee


def test_the_bindings_are_the_declared_structures_field_for_field():
    for declared, mirror in (
        (structs.PROBLEM, binding._Problem),
        (structs.OUTPUTS, binding._Outputs),
    ):
        assert [n for n, _ in mirror._fields_] == [f.name for f in declared.fields]


def test_a_field_added_to_the_declaration_reaches_the_c_and_the_ctypes_alike():
    added = structs.Field("added", structs.Scalar.SMALL, "a probe's field")
    fields = list(structs.PROBLEM.fields)
    fields.insert(fields.index(structs.PROBLEM.field("h")), added)
    declared = dataclasses.replace(structs.PROBLEM, fields=tuple(fields))
    mirror = {"formation_problem": structs.ctypes_structure(declared)}
    c = c_layouts(mirror, declared=(declared, structs.OUTPUTS))
    assert mismatches(mirror, c) == []
    assert c["formation_problem"]["added"].size == 1
    before = ctypes_layout(binding._Problem)
    assert c["formation_problem"]["h"].offset > before["h"].offset
    assert c["formation_problem"]["-"].size > before["-"].size

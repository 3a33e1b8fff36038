"""The interface as C: the named positions, sizes and slots (``templates/interface.h.in``) that
the driver, the controller and the exported header use instead of numbers, and the shared
numbers' rules (``templates/shared_rules.c.in``) that the exported step checks by."""

import enum
import textwrap
from collections.abc import Iterable

from formation.control.engine.template import render
from formation.control.interface.filtering import (
    ClearanceIn,
    ClearanceOut,
    FilterIn,
    FilterOut,
    ScreenOut,
)
from formation.control.interface.memory import SWITCH_MEMORY, Block, Decision
from formation.control.interface.obstacle import OBSTACLE, Obstacle
from formation.control.interface.parameters import (
    ABOVE,
    MAX_MAGNITUDE,
    NO_LIMIT,
    SHARED,
    Feature,
    Rule,
    Shared,
)
from formation.control.interface.signals import (
    ARGS,
    DESIRED,
    MEASURED,
    MEASURED_SIZE,
    RESULTS,
    STAGE_ARGS,
    STAGE_RESULTS,
    DecideIn,
    DecideOut,
    EstimateIn,
    EstimateOut,
    FollowerIn,
    FollowerOut,
    MeasureIn,
    MeasureOut,
    Port,
    SenseIn,
    SenseOut,
    StageIn,
    StageOut,
)
from formation.control.interface.structs import Struct


def _rows(prefix: str, members: Iterable[enum.IntEnum], notes: dict[str, str]) -> str:
    return ",\n".join(
        f"  {prefix}{m.name} = {int(m)}" + (f" /* {notes[m.name]} */" if m.name in notes else "")
        for m in members
    )


def _measured_rows() -> str:
    rows, at = [], 0
    for port in MEASURED:
        name = f"FORMATION_MEASURED_{port.name}"
        rows.append(f"  {name} = {at}, {name}_SIZE = {port.size}")
        at += port.size
    return ",\n".join(rows)


def interface_defines(memory: int) -> str:
    """The interface's C names (``FORMATION_IN_*``, ``FORMATION_OUT_*``, ``FORMATION_STAGE_*``,
    ``FORMATION_MEASURE_IN_*``, ``FORMATION_DECIDE_IN_*``, ``FORMATION_SENSE_IN_*``,
    ``FORMATION_ESTIMATE_IN_*``, ``FORMATION_FILTER_IN_*``,
    ``FORMATION_FILTER_OUT_*``, ``FORMATION_CLEARANCE_IN_*``, ``FORMATION_CLEARANCE_OUT_*``,
    ``FORMATION_DECISION_*``, ``FORMATION_SHARED_*``, ``FORMATION_OBSTACLE_*``) and sizes,
    ``FORMATION_DECISIONS`` ``memory``: the most slots a follower of the configurations built
    carries (:func:`~formation.control.interface.sizes.memory_stride`)."""
    memory_ports = (FollowerIn.DECISIONS, FollowerOut.DECIDED, StageIn.DECISIONS)

    def size(port: Port) -> str:
        # IntEnums of equal position compare equal across classes: identity, not ==
        return (
            "up to FORMATION_DECISIONS" if any(port is m for m in memory_ports) else str(port.size)
        )

    ports_in = {p.name: f"{size(p)}: {p.doc}" for p in FollowerIn}
    ports_out = {p.name: f"{size(p)}: {p.doc}" for p in FollowerOut}
    stage_in = {p.name: f"{size(p)}: {p.doc}" for p in StageIn}
    slots = {s.name: f"{s.block.name.lower()}: {s.doc}" for s in Decision}
    shared = {s.name: f"{s.unit}: {s.doc}" for s in Shared}
    return str(
        render(
            "interface.h.in",
            {
                "ARGS": str(ARGS),
                "RESULTS": str(RESULTS),
                "STAGE_ARGS": str(STAGE_ARGS),
                "STAGE_RESULTS": str(STAGE_RESULTS),
                "DECISIONS": str(memory),
                "SWITCH_MEMORY": str(SWITCH_MEMORY),
                "FRAME": str(Block.FRAME.size),
                "OBSTACLE": str(OBSTACLE),
                "DESIRED": str(DESIRED),
                "SHARED": str(SHARED),
                "MAX_MAGNITUDE": repr(MAX_MAGNITUDE),
                "IN_ROWS": _rows("FORMATION_IN_", FollowerIn, ports_in),
                "OUT_ROWS": _rows("FORMATION_OUT_", FollowerOut, ports_out),
                "STAGE_IN_ROWS": _rows("FORMATION_STAGE_IN_", StageIn, stage_in),
                "STAGE_OUT_ROWS": _rows("FORMATION_STAGE_OUT_", StageOut, {}),
                "MEASURE_IN_ROWS": _rows("FORMATION_MEASURE_IN_", MeasureIn, {}),
                "MEASURE_OUT_ROWS": _rows("FORMATION_MEASURE_OUT_", MeasureOut, {}),
                "DECIDE_IN_ROWS": _rows("FORMATION_DECIDE_IN_", DecideIn, {}),
                "DECIDE_OUT_ROWS": _rows("FORMATION_DECIDE_OUT_", DecideOut, {}),
                "SENSE_IN_ROWS": _rows("FORMATION_SENSE_IN_", SenseIn, {}),
                "SENSE_OUT_ROWS": _rows("FORMATION_SENSE_OUT_", SenseOut, {}),
                "ESTIMATE_IN_ROWS": _rows("FORMATION_ESTIMATE_IN_", EstimateIn, {}),
                "ESTIMATE_OUT_ROWS": _rows("FORMATION_ESTIMATE_OUT_", EstimateOut, {}),
                "FILTER_IN_ROWS": _rows("FORMATION_FILTER_IN_", FilterIn, {}),
                "FILTER_OUT_ROWS": _rows("FORMATION_FILTER_OUT_", FilterOut, {}),
                "SCREEN_OUT_ROWS": _rows("FORMATION_SCREEN_OUT_", ScreenOut, {}),
                "CLEARANCE_IN_ROWS": _rows("FORMATION_CLEARANCE_IN_", ClearanceIn, {}),
                "CLEARANCE_OUT_ROWS": _rows("FORMATION_CLEARANCE_OUT_", ClearanceOut, {}),
                "BLOCKS": ", ".join(f"{b.name.lower()} {b.size}" for b in Block),
                "DECISION_ROWS": _rows("FORMATION_DECISION_", Decision, slots),
                "SHARED_ROWS": _rows("FORMATION_SHARED_", Shared, shared),
                "OBSTACLE_ROWS": _rows("FORMATION_OBSTACLE_", Obstacle, {}),
                "MEASURED": str(MEASURED_SIZE),
                "MEASURED_ROWS": _measured_rows(),
            },
        )
    )


def _default(value: float) -> str:
    if abs(value) == NO_LIMIT:
        return ("-" if value < 0 else "") + "FORMATION_NO_LIMIT"
    return repr(value)


def shared_rules() -> str:
    """The tables the exported step checks ``shared[]`` by."""
    return str(
        render(
            "shared_rules.c.in",
            {
                "RULE_ROWS": _rows("FORMATION_RULE_", Rule, {}),
                "FEATURE_ROWS": _rows("FORMATION_FEATURE_", Feature, {}),
                "RULES": ", ".join(f"FORMATION_RULE_{s.rule.name}" for s in Shared),
                "FEATURES": ", ".join(f"FORMATION_FEATURE_{s.feature.name}" for s in Shared),
                "DEFAULTS": ", ".join(_default(s.default) for s in Shared),
                "ORDERINGS": str(len(ABOVE)),
                "ABOVE": ", ".join(
                    f"{{FORMATION_SHARED_{a.name}, FORMATION_SHARED_{b.name}}}" for a, b in ABOVE
                ),
            },
        )
    )


_WIDTH = 99
"""The longest line of a rendered structure."""


def _comment(text: str, indent: str) -> str:
    lines = textwrap.wrap(text, _WIDTH - len(indent) - 4)
    if len(lines) == 1:
        return f"{indent}/* {lines[0]} */"
    return "\n".join(
        [f"{indent}/* {lines[0]}", *(f"{indent} * {line}" for line in lines[1:]), f"{indent} */"]
    )


def _field_rows(struct: Struct) -> str:
    width = max(len(f.declaration()) for f in struct.fields)
    rows = []
    for f in struct.fields:
        row = f"  {f.declaration():<{width}} /* {f.doc} */"
        rows.append(row if len(row) <= _WIDTH else f"{_comment(f.doc, '  ')}\n  {f.declaration()}")
    return "\n".join(rows)


def struct_typedef(struct: Struct) -> str:
    """``struct``'s C ``typedef``, each field with its comment (``templates/struct.h.in``)."""
    values = {"DOC": _comment(struct.doc, ""), "NAME": struct.name, "FIELDS": _field_rows(struct)}
    return str(render("struct.h.in", values)).rstrip("\n")


def struct_typedefs(structs: Iterable[Struct]) -> str:
    """:func:`struct_typedef` of each of ``structs``, in order."""
    return "\n\n".join(struct_typedef(s) for s in structs)

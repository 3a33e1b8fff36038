"""The interface as C: the named positions, sizes and slots (``templates/interface.h.in``) that
the driver, the controller and the exported header use instead of numbers, and the shared
numbers' rules (``templates/shared_rules.c.in``) that the exported step checks by."""

import enum
from collections.abc import Iterable

from formation.control.engine.template import render
from formation.control.interface.memory import SWITCH_MEMORY, Block, Decision
from formation.control.interface.obstacle import OBSTACLE, Obstacle
from formation.control.interface.parameters import (
    ABOVE,
    MAX_MAGNITUDE,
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
    FollowerIn,
    FollowerOut,
    MeasureIn,
    StageIn,
    StageOut,
)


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
    ``FORMATION_DECISION_*``, ``FORMATION_SHARED_*``, ``FORMATION_OBSTACLE_*``) and sizes,
    ``FORMATION_DECISIONS`` ``memory``: the most slots a follower of the configurations built
    carries (:func:`~formation.control.interface.sizes.memory_stride`)."""
    ports_in = {p.name: f"{p.size}: {p.doc}" for p in FollowerIn}
    ports_out = {p.name: f"{p.size}: {p.doc}" for p in FollowerOut}
    stage_in = {p.name: f"{p.size}: {p.doc}" for p in StageIn}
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
                "DECIDE_IN_ROWS": _rows("FORMATION_DECIDE_IN_", DecideIn, {}),
                "BLOCKS": ", ".join(f"{b.name.lower()} {b.size}" for b in Block),
                "DECISION_ROWS": _rows("FORMATION_DECISION_", Decision, slots),
                "SHARED_ROWS": _rows("FORMATION_SHARED_", Shared, shared),
                "OBSTACLE_ROWS": _rows("FORMATION_OBSTACLE_", Obstacle, {}),
                "MEASURED": str(MEASURED_SIZE),
                "MEASURED_ROWS": _measured_rows(),
            },
        )
    )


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
                "ORDERINGS": str(len(ABOVE)),
                "ABOVE": ", ".join(
                    f"{{FORMATION_SHARED_{a.name}, FORMATION_SHARED_{b.name}}}" for a, b in ABOVE
                ),
            },
        )
    )

"""The structures C shares with its callers, declared once: each field's name, C type and (for
the rollout driver's, which Python fills through ctypes) ctypes type. The C ``typedef`` s are
rendered from these (``templates/struct.h.in``) and :func:`ctypes_structure` builds the ctypes
mirror from the same rows, so a field declared here is in both, in the same place."""

import ctypes
import enum
from dataclasses import dataclass


class Scalar(enum.Enum):
    """A field's element type: its C name and its ctypes type (None: C only)."""

    c: str
    ctype: type | None

    def __new__(cls, c: str, ctype: type | None) -> "Scalar":
        member = object.__new__(cls)
        member._value_ = c
        member.c, member.ctype = c, ctype
        return member

    LONG_LONG = "long long", ctypes.c_longlong
    INT = "int", ctypes.c_int32
    SMALL = "signed char", ctypes.c_int8
    DOUBLE = "double", ctypes.c_double
    REAL = "formation_real", None
    """The exported controller's number type (``double``, or ``float`` for ``--float``)."""


class Access(enum.Enum):
    """A field's value, or a pointer to its elements: read only or written."""

    VALUE = enum.auto()
    READ = enum.auto()
    WRITE = enum.auto()


@dataclass(frozen=True)
class Field:
    """A structure's field: ``scalar`` elements, a pointer to them unless ``access`` is VALUE,
    an array of ``shape`` (C extents, numbers or macro names) if any, documented by ``doc``."""

    name: str
    scalar: Scalar
    doc: str
    access: Access = Access.VALUE
    shape: tuple[str, ...] = ()

    def declaration(self) -> str:
        """The field as C declares it (without its comment)."""
        const = "const " if self.access is Access.READ else ""
        star = "" if self.access is Access.VALUE else "*"
        extents = "".join(f"[{n}]" for n in self.shape)
        return f"{const}{self.scalar.c}{star} {self.name}{extents};"

    def ctype(self) -> type:
        """The field's ctypes type."""
        if self.scalar.ctype is None or self.shape:
            raise TypeError(f"{self.name}: {self.scalar.c} has no ctypes mirror")
        kind: type = self.scalar.ctype
        return kind if self.access is Access.VALUE else ctypes.POINTER(kind)


@dataclass(frozen=True)
class Struct:
    """A C structure: its ``typedef`` name, what it is, its fields in order."""

    name: str
    doc: str
    fields: tuple[Field, ...]

    def field(self, name: str) -> Field:
        """The field called ``name``."""
        return next(f for f in self.fields if f.name == name)


def ctypes_structure(struct: Struct) -> type[ctypes.Structure]:
    """``struct``'s ctypes mirror, field for field."""
    fields = [(f.name, f.ctype()) for f in struct.fields]
    return type(struct.name, (ctypes.Structure,), {"_fields_": fields, "__doc__": struct.doc})


_LL, _D, _I8, _I = Scalar.LONG_LONG, Scalar.DOUBLE, Scalar.SMALL, Scalar.INT
_R, _W = Access.READ, Access.WRITE

PROBLEM = Struct(
    "formation_problem",
    "A rollout: the formation as index arrays, its inputs, the step and the sampling.",
    (
        Field("size", _LL, "sizeof(formation_problem) as the caller laid it out"),
        Field("robots", _LL, "R"),
        Field("followers", _LL, "F"),
        Field("obstacles", _LL, "O"),
        Field("steps", _LL, "the steps rolled out"),
        Field("order", _LL, "(F,) follower indices, leaders first", _R),
        Field("kernel", _LL, "(F,) the follower's configuration index", _R),
        Field("leaders", _LL, "(F, 2) robot indices; -1: none", _R),
        Field("switching", _LL, "(F,) 1: switches to the obstacle law near obstacles", _R),
        Field("gains", _D, "(F, 3) [d, alpha1, alpha2]", _R),
        Field("own_obstacle", _D, "(F, OBSTACLE) an obstacle law's obstacle", _R),
        Field("shared", _D, "the shared numbers", _R),
        Field("decisions", _D, "(F, memory) at the start", _R),
        Field("pose0", _D, "(R, 3) at the start", _R),
        Field(
            "obstacle_rows",
            _D,
            "(steps, O, OBSTACLE), row stride obstacle_stride (0: static)",
            _R,
        ),
        Field("obstacle_stride", _LL, "obstacle_rows' row stride"),
        Field("desired", _D, "(steps, F, DESIRED) shapes and rates, row stride below", _R),
        Field("desired_stride", _LL, "desired's row stride (0: one row)"),
        Field("lead", _D, "(steps, 6): the leader's [v, w] at t, t + h/2, t + h", _R),
        Field("h", _D, "s: the step"),
        Field("delay", _LL, "sampled rollouts: the measurements' delay in steps"),
        Field("window", _LL, "sampled rollouts: the velocity estimate's window in steps"),
        Field("estimate", _LL, "sampled rollouts: 1: followers estimate leaders' velocities"),
        Field("noise", _D, "(steps + 1, F, NOISE): [l, psi, v, w] per leader slot", _R),
        Field("prior_velocity", _D, "(R, 2): what is heard before the first delayed sample", _R),
        Field("ticks", _LL, "sampled rollouts: steps per control tick (at least 1)"),
        Field("desired_rows", _LL, "rows of desired: 1 (stride 0) or steps"),
        Field("obstacle_steps", _LL, "rows of obstacle_rows: 1 (stride 0) or steps"),
        Field("noise_rows", _LL, "sampled rollouts: rows of noise, steps + 1"),
        Field("filter", _D, "the safety filter's numbers (FORMATION_FILTER_*)", _R),
        Field("leader_command", _D, "[v, w] the lead robot applied before the start", _R),
        Field("obstacle_before", _D, "(O, OBSTACLE) a step before the start, NULL: none", _R),
        Field("stage", _LL, "(F,) the follower's stage kernel (its configuration's)", _R),
    ),
)

OUTPUTS = Struct(
    "formation_outputs",
    "What a rollout writes: a row per sample (steps + 1); those that may be NULL are not kept.",
    (
        Field("pose", _D, "(steps + 1, R, 3)", _W),
        Field("control", _D, "(steps + 1, R, 2)", _W),
        Field("sin_gap", _D, "(steps + 1, R) or NULL", _W),
        Field("mode", _I8, "(steps + 1, R)", _W),
        Field("obstacle", _I, "(steps + 1, R) or NULL", _W),
        Field("samples", _LL, "written: rows filled; fewer than steps + 1 when the last is insane"),
        Field("diverged_robot", _LL, "written: the first robot of the insane sample, -1: none"),
        Field("diverged_reason", _LL, "written: why (FORMATION_INSANE_*), 0: none"),
        Field(
            "decisions",
            _D,
            "(F, memory) or NULL: the memory a rollout from the last sample starts with",
            _W,
        ),
        Field("nominal", _D, "(steps + 1, R, 2) or NULL: the laws' commands before the filter", _W),
        Field(
            "filtered", _I8, "(steps + 1, R) or NULL: the filter's FORMATION_FILTER_STATUS_*", _W
        ),
    ),
)

ENGINE_STRUCTS = (PROBLEM, OUTPUTS)
"""The structures the rollout driver shares with its ctypes bindings."""

"""The engine's C source: the CasADi-generated follower kernels in :data:`UNITS` translation
units (compiled in parallel), and the driver's unit: the stage kernels the exact path calls
(static, so gcc may inline them), generated tables that call a kernel by its id, one
follower's control at a tick (``controller.c``, also exported as the embeddable controller)
and the fixed driver (``driver.c``). It depends on no formation: built once per
machine and CasADi version, then found in the compile cache by a hash of what writes this text
(:func:`engine_recipe`), without writing it."""

import enum
import re
import warnings
from collections.abc import Sequence
from importlib import resources
from pathlib import Path

import casadi as ca

from formation.control.engine import provenance
from formation.control.engine.boundary import EngineStatus
from formation.control.engine.compiler import CompilerError, Recipe
from formation.control.engine.divergence import (
    MAX_DISTANCE_M,
    MAX_SPEED,
    MAX_TURN_RATE,
    Insane,
)
from formation.control.engine.kernels import KernelSet
from formation.control.engine.template import render
from formation.control.interface.header import interface_defines, struct_typedefs
from formation.control.interface.signals import ARGS, RESULTS, STAGE_ARGS, STAGE_RESULTS
from formation.control.interface.sizes import memory_size
from formation.control.interface.structs import ENGINE_STRUCTS, Struct
from formation.control.laws.barrier import (
    NEIGHBOUR,
    NEIGHBOURS,
    OBSTACLES,
    FilterParam,
    Neighbour,
    Status,
)
from formation.control.laws.sensing import NOISE_PER_LEADER, SLOTS
from formation.control.model.modes import Mode

LIBRARY = "formation_engine"
SYMBOLS = ("formation_engine_exact", "formation_engine_sampled", "formation_engine_version")
VERSION = 10
"""The driver's ABI version, checked on load."""


_UNCHECKED = re.compile(r"arg\[(\d+)\]\? arg\[\1\]\[(\d+)\] : 0")
_LEFT = re.compile(r"arg\[\d+\]\s*\?")
"""An input NULL test in any other form than the one replaced."""
_WRAPPED = re.compile(
    r"(?:\bw\w* = |casadi_copy\()arg\[(\d+)\] \? arg\[\1\](?:\[\d+\]|\+\d+)? : (?:casadi_zeros|0)\b"
)
"""The NULL tests of a kernel built of calls (the safety filter's loops: an MX function's work
variables and copies), kept: its calls may pass NULL for an input."""


def check_kernel_sizes(kernels: KernelSet) -> None:
    """The driver hands each follower kernel a table of exactly ARGS inputs and RESULTS
    outputs: a kernel that wants more pointer slots (a CasADi call node does) would read past
    it. Raised when building, before any C is written."""
    for f in kernels.followers:
        if (f.n_in(), f.sz_arg(), f.n_out(), f.sz_res()) != (ARGS, ARGS, RESULTS, RESULTS):
            raise RuntimeError(
                f"{f.name()} takes {f.sz_arg()} argument and {f.sz_res()} result slots; "
                f"the driver's table has {ARGS} and {RESULTS}"
            )


def check_stage_sizes(kernels: KernelSet) -> None:
    """As :func:`check_kernel_sizes`, for the stage kernels' table."""
    tables = [(f, STAGE_RESULTS) for f in kernels.stages] + [(f, RESULTS) for f in kernels.deciders]
    for f, results in tables:
        wanted = (STAGE_ARGS, STAGE_ARGS, results, results)
        if (f.n_in(), f.sz_arg(), f.n_out(), f.sz_res()) != wanted:
            raise RuntimeError(
                f"{f.name()} takes {f.sz_arg()} argument and {f.sz_res()} result slots; "
                f"the driver's table has {STAGE_ARGS} and {results}"
            )


def kernel_defines(kernels: KernelSet, *, stages: bool = False) -> str:
    """The kernels' largest work sizes (with ``stages``, the stage kernels' too) and the slot
    layout, as C macros."""
    check_kernel_sizes(kernels)
    if stages:
        check_stage_sizes(kernels)
    every = kernels.engine() if stages else kernels.all()
    sizes = {
        "SZ_ARG": max(int(f.sz_arg()) for f in every),
        "SZ_RES": max(int(f.sz_res()) for f in every),
        "SZ_IW": max(int(f.sz_iw()) for f in every),
        "SZ_W": max(int(f.sz_w()) for f in every),
    }
    enums = [
        _enum("FORMATION_MODE_", Mode, "The law a robot runs."),
        _enum("FORMATION_FILTER_", FilterParam, "The safety filter's numbers."),
        _enum("FORMATION_FILTER_STATUS_", Status, "What the safety filter did."),
        _enum("FORMATION_NEIGHBOUR_", Neighbour, "A robot's row as a safety filter senses it."),
        _enum("FORMATION_STATUS_", EngineStatus, "What the driver returns."),
        _enum("FORMATION_INSANE_", Insane, "Why a sample left sane bounds."),
    ]
    values = {
        **{name: str(max(size, 1)) for name, size in sizes.items()},
        "KERNELS": str(len(kernels.followers)),
        "SWITCHING": str(int(any(c.switch for c in kernels.held()))),
        "VERSION": str(VERSION),
        "INTERFACE": interface_defines(kernels.memory()).rstrip("\n"),
        "NEIGHBOURS": str(NEIGHBOURS),
        "NEIGHBOUR": str(NEIGHBOUR),
        "SENSED": str(OBSTACLES),
        "NOISE": str(SLOTS * NOISE_PER_LEADER),
        "NOISE_PER_LEADER": str(NOISE_PER_LEADER),
        "MAX_DISTANCE": repr(MAX_DISTANCE_M),
        "MAX_SPEED": repr(MAX_SPEED),
        "MAX_TURN_RATE": repr(MAX_TURN_RATE),
        "ENUMS": "".join(enums).rstrip("\n"),
    }
    return str(render("kernel_defines.h.in", values)).rstrip("\n")


def _enum(prefix: str, members: type[enum.IntEnum], comment: str) -> str:
    rows = ",\n".join(f"  {prefix}{m.name} = {m.value}" for m in members)
    return str(render("enum.h.in", {"COMMENT": comment, "ROWS": rows}))


def _cases(functions: Sequence[ca.Function]) -> str:
    """A ``switch``'s cases calling each of ``functions`` by its index."""
    return "\n".join(
        f"    case {i}: return {f.name()}(arg, res, iw, w, 0);" for i, f in enumerate(functions)
    )


def memory_sizes(kernels: KernelSet) -> str:
    """The memory slots of each configuration :meth:`~KernelSet.held`, as a C initializer's
    numbers (by configuration index)."""
    return ", ".join(str(memory_size(c)) for c in kernels.held())


def kernel_table(kernels: KernelSet) -> str:
    """A ``switch`` calling a follower kernel by its id, and each configuration's memory."""
    values = {"CASES": _cases(kernels.followers), "MEMORY": memory_sizes(kernels)}
    return str(render("kernel_table.c.in", values))


def stage_tables(kernels: KernelSet) -> str:
    """``switch`` es calling a stage kernel by its id (:func:`~.kernels.stage_id`), and a
    deciding one by the same id."""
    values = {
        "STAGES": str(len(kernels.stages)),
        "STAGE_CASES": _cases(kernels.stages),
        "DECIDER_CASES": _cases(kernels.deciders),
    }
    return str(render("stage_tables.c.in", values))


def generated_kernels(kernels: KernelSet, real: str = "double") -> str:
    """The kernels' CasADi-generated C, with ``casadi_real`` ``real``: one file."""
    return _generated(kernels.all(), real, "formation_")


def _generated(functions: Sequence[ca.Function], real: str, prefix: str) -> str:
    """``functions``' CasADi-generated C; its internal symbols start with ``prefix``."""
    options: dict[str, str | bool] = {"prefix": prefix, "with_header": False, "casadi_real": real}
    generator = ca.CodeGenerator(f"{LIBRARY}.c", options)
    for f in functions:
        generator.add(f)
    # dump(), not generate(): no file is written, and CasADi loads no filesystem plugin (its
    # RTLD_DEEPBIND dlopen aborts a process run under AddressSanitizer).
    generated = str(
        render(
            "kernels_banner.c.in",
            {"VERSION": str(ca.CasadiMeta.version()), "GENERATED": generator.dump()},
        )
    )
    try:
        return strip_input_checks(generated)
    except PatchError as e:
        warnings.warn(f"{e}: the kernels keep them (slower, same numbers)", PatchWarning, 2)
        return generated


class PatchError(CompilerError):
    """CasADi's output no longer has the form a patch of it expects."""


class PatchWarning(UserWarning):
    """A patch of CasADi's output did not apply; its output is used as CasADi wrote it."""


def strip_input_checks(generated: str) -> str:
    """``generated`` without its input NULL tests: the driver passes every input (a zero vector
    for an absent leader), so the reads need not test each input pointer. Outputs keep theirs
    (NULL: not wanted). Raises PatchError unless every test had the one form replaced."""
    unchecked, count = _UNCHECKED.subn(r"arg[\1][\2]", generated)
    if count == 0 or _LEFT.search(_WRAPPED.sub("", unchecked)):
        raise PatchError(f"CasADi's input NULL checks changed form ({count} replaced)")
    return unchecked


ENGINE_TEMPLATES = (
    "driver_unit.c.in",
    "kernel_defines.h.in",
    "enum.h.in",
    "kernel_table.c.in",
    "stage_tables.c.in",
    "kernels_banner.c.in",
    "interface.h.in",
    "struct.h.in",
)
"""The templates the engine's units are rendered from (part of its cache key)."""

UNITS = 4
"""The follower kernels' translation units. One unit of 500 KB took gcc -O3 about 11 s on one
core; split, the compiler runs on every core (the source, and so the cache key, is the same on
every machine). The driver's unit, with the stage kernels, takes about 5 s: the others, about
6 s of one core together."""


def _prototypes(functions: Sequence[ca.Function]) -> str:
    return "\n".join(
        f"int {f.name()}(const casadi_real** arg, casadi_real** res, casadi_int* iw, "
        "casadi_real* w, int mem);"
        for f in functions
    )


def engine_sources(kernels: KernelSet | None = None) -> dict[str, str]:
    """The engine's translation units by file name (deterministic: the same text for the same
    CasADi), the driver's first: the longest to compile, it starts first. The follower kernels
    are dealt to the other units in turn, so each gets its share of the large trail kernels;
    the driver's unit declares them and defines the stage kernels."""
    kernels = kernels or KernelSet()
    followers = kernels.followers
    groups: list[tuple[ca.Function, ...]] = [followers[k::UNITS] for k in range(UNITS)]
    groups[0] = (*groups[0], *kernels.others())
    units = {f"{LIBRARY}.c": driver_unit(kernels, inline=True)}
    for k, group in enumerate(groups):
        units[f"{LIBRARY}_kernels_{k}.c"] = _generated(group, "double", f"formation_{k}_")
    return units


def driver_unit(
    kernels: KernelSet, structs: Sequence[Struct] = ENGINE_STRUCTS, *, inline: bool = False
) -> str:
    """The driver's translation unit: it declares the kernels (defined in the other units) and
    the ``structs`` it shares with its ctypes bindings. With ``inline``, it defines the stage
    kernels itself (static, so gcc may inline each into the only call of it)."""
    staged = (*kernels.stages, *kernels.deciders)
    inlined = _generated(staged, "double", "formation_s_") if inline else ""
    values = {
        "INLINED": inlined.rstrip("\n"),
        "STRUCTS": struct_typedefs(structs),
        "PROTOTYPES": _prototypes(kernels.all() if inline else kernels.engine()),
        "DEFINES": kernel_defines(kernels, stages=True),
        "TABLE": kernel_table(kernels).rstrip("\n"),
        "STAGE_TABLES": stage_tables(kernels).rstrip("\n"),
        "FIXED": fixed_source("controller.h", "controller.c", "driver.c"),
    }
    return str(render("driver_unit.c.in", values))


def engine_recipe() -> Recipe:
    """The engine's units as a recipe: keyed by the files of this module and of every module of
    formation it imports (the kernels, the laws, the interface), and the engine's C and template
    files."""
    folder = resources.files("formation.control.engine")
    data = [Path(str(f)) for f in folder.iterdir() if f.name.endswith((".c", ".h"))]
    data += [Path(str(folder.joinpath("templates", name))) for name in ENGINE_TEMPLATES]
    return Recipe(inputs=provenance.digest(__name__, data), make=engine_sources)


def fixed_source(*names: str) -> str:
    """The engine's hand-written C files, in order."""
    folder = resources.files("formation.control.engine")
    return "\n".join(folder.joinpath(name).read_text() for name in names)


_DEFINITION = re.compile(r"^(?:static int|CASADI_SYMBOL_EXPORT (?:int|void)) (\w+)\((.*)\) ?\{$")
_WORKSPACE = ("iw", "w", "mem")
_SCRATCH = re.compile(r"^  w_scratch = w\+\d+;$")
"""A map's scratch pointer, which its loop may not use (the safety filter's loops)."""


def mark_unused(source: str, defined: Sequence[str] = ()) -> str:
    """CasADi's functions take work arrays and a memory index that the laws never use;
    ``(void)`` them so the code builds under ``-Wextra -Werror``. Raises PatchError unless the
    definition of each function of ``defined`` (those ``source`` must define) had the form
    marked."""
    lines, marked = [], set()
    for line in source.splitlines():
        lines.append(line)
        if _SCRATCH.match(line):
            lines.append("  (void)w_scratch;")
        found = _DEFINITION.match(line)
        if found is not None:
            marked.add(found.group(1))
            names = [p.split()[-1].lstrip("*") for p in found.group(2).split(",")]
            used = [n for n in names if n in _WORKSPACE]
            if used:
                lines.append("  " + " ".join(f"(void){n};" for n in used))
    missing = [name for name in defined if name not in marked]
    if missing:
        raise PatchError(f"CasADi's definitions changed form ({', '.join(missing)} not marked)")
    return "\n".join(lines) + "\n"


def unused_marked(source: str, defined: Sequence[str] = ()) -> str:
    """:func:`mark_unused`'s ``source``; where CasADi's definitions changed form, ``source``
    as CasADi wrote it with the unused-parameter warning off around it (a PatchWarning)."""
    try:
        return mark_unused(source, defined)
    except PatchError as e:
        warnings.warn(f"{e}: its unused parameters are left unmarked", PatchWarning, 2)
        return str(render("unused_allowed.c.in", {"GENERATED": source.rstrip("\n")}))

"""The engine's C source: the CasADi-generated kernels in :data:`UNITS` translation units
(compiled in parallel), and the driver's unit: a generated table that calls a follower kernel
by its id, one follower's control at a tick (``controller.c``, also exported as the embeddable
controller) and the fixed driver (``driver.c``). It depends on no formation: built once per
machine and CasADi version, then found in the compile cache by a hash of what writes this text
(:func:`engine_recipe`), without writing it."""

import enum
import re
from collections.abc import Sequence
from importlib import resources
from pathlib import Path

import casadi as ca

from formation.control.engine import provenance
from formation.control.engine.boundary import EngineStatus
from formation.control.engine.compiler import Recipe
from formation.control.engine.divergence import (
    MAX_DISTANCE_M,
    MAX_SPEED,
    MAX_TURN_RATE,
    Insane,
)
from formation.control.engine.kernels import KernelSet
from formation.control.laws.barrier import (
    NEIGHBOUR,
    NEIGHBOURS,
    OBSTACLES,
    FilterParam,
    Neighbour,
    Status,
)
from formation.control.laws.sensing import NOISE_PER_LEADER, SLOTS
from formation.control.laws.slots import (
    DECISIONS,
    DESIRED,
    OBSTACLE,
    SHARED,
    Decision,
    Obstacle,
    Shared,
)
from formation.control.model.modes import Mode

LIBRARY = "formation_engine"
SYMBOLS = ("formation_engine_exact", "formation_engine_sampled", "formation_engine_version")
VERSION = 8
"""The driver's ABI version, checked on load."""


_UNCHECKED = re.compile(r"arg\[(\d+)\]\? arg\[\1\]\[(\d+)\] : 0")
_LEFT = re.compile(r"arg\[\d+\]\s*\?")
"""An input NULL test in any other form than the one replaced."""


ARGS, RESULTS = 12, 5
"""A follower kernel's inputs and outputs."""
STAGE_ARGS = 16
"""A stage kernel's inputs (one output): the driver's pointer table has this many slots."""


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
    for f, results in [(f, 1) for f in kernels.stages] + [(f, 5) for f in kernels.deciders]:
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
    every = (*kernels.all(), *((*kernels.stages, *kernels.deciders) if stages else ()))
    sizes = [
        (max(int(f.sz_arg()) for f in every), "ARG"),
        (max(int(f.sz_res()) for f in every), "RES"),
        (max(int(f.sz_iw()) for f in every), "IW"),
        (max(int(f.sz_w()) for f in every), "W"),
    ]
    defines = "\n".join(f"#define FORMATION_SZ_{name} {max(size, 1)}" for size, name in sizes)
    if stages:
        defines += f"\n#define FORMATION_STAGES {len(kernels.stages)}"
    return f"""
/* Generated: the kernels' largest work sizes and the slots' layout. */
{defines}
#define FORMATION_KERNELS {len(kernels.followers)}
#define FORMATION_VERSION {VERSION}
#define FORMATION_ARGS {ARGS}
#define FORMATION_STAGE_ARGS {STAGE_ARGS}
#define FORMATION_RESULTS {RESULTS}
#define FORMATION_DECISIONS {DECISIONS}
#define FORMATION_OBSTACLE {OBSTACLE}
#define FORMATION_DESIRED {DESIRED}
#define FORMATION_SHARED {SHARED}
#define FORMATION_NEIGHBOURS {NEIGHBOURS}
#define FORMATION_NEIGHBOUR {NEIGHBOUR}
#define FORMATION_SENSED {OBSTACLES}
#define FORMATION_NOISE {SLOTS * NOISE_PER_LEADER}
#define FORMATION_NOISE_PER_LEADER {NOISE_PER_LEADER}
#define FORMATION_MAX_DISTANCE {MAX_DISTANCE_M!r}
#define FORMATION_MAX_SPEED {MAX_SPEED!r}
#define FORMATION_MAX_TURN_RATE {MAX_TURN_RATE!r}
{_enum("FORMATION_DECISION_", Decision, "A follower's decisions, held from tick to tick.")}
{_enum("FORMATION_SHARED_", Shared, "The numbers every follower shares.")}
{_enum("FORMATION_OBSTACLE_", Obstacle, "An obstacle's row.")}
{_enum("FORMATION_MODE_", Mode, "The law a robot runs.")}
{_enum("FORMATION_FILTER_", FilterParam, "The safety filter's numbers.")}
{_enum("FORMATION_FILTER_STATUS_", Status, "What the safety filter did.")}
{_enum("FORMATION_NEIGHBOUR_", Neighbour, "A robot's row as a safety filter senses it.")}
{_enum("FORMATION_STATUS_", EngineStatus, "What the driver returns.")}
{_enum("FORMATION_INSANE_", Insane, "Why a sample left sane bounds.")}"""


def _enum(prefix: str, members: type[enum.IntEnum], comment: str) -> str:
    rows = ",\n".join(f"  {prefix}{m.name} = {m.value}" for m in members)
    return f"/* {comment} */\nenum {{\n{rows}\n}};"


def kernel_table(kernels: KernelSet) -> str:
    """A ``switch`` calling a follower kernel by its id."""
    cases = "\n".join(
        f"    case {i}: return {f.name()}(arg, res, iw, w, 0);"
        for i, f in enumerate(kernels.followers)
    )
    return f"""
/* Generated: the follower kernels by id. */
static int formation_kernel_by_id(long long id, const casadi_real** arg, casadi_real** res,
    casadi_int* iw, casadi_real* w) {{
  switch (id) {{
{cases}
    default: return -1;
  }}
}}
"""


def stage_table(kernels: KernelSet) -> str:
    """``switch`` es calling a stage kernel by its id, and a deciding one by its
    configuration's."""
    return _table("stage", kernels.stages) + _table("decider", kernels.deciders)


def _table(kind: str, functions: Sequence[ca.Function]) -> str:
    cases = "\n".join(
        f"    case {i}: return {f.name()}(arg, res, iw, w, 0);" for i, f in enumerate(functions)
    )
    return f"""
/* Generated: the {kind} kernels by id. */
static int formation_{kind}_by_id(long long id, const casadi_real** arg, casadi_real** res,
    casadi_int* iw, casadi_real* w) {{
  switch (id) {{
{cases}
    default: return -1;
  }}
}}
"""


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
    generated = (
        f"/* The kernels: generated by CasADi {ca.CasadiMeta.version()} (runtime output not "
        "copyrighted; its template code MIT-0). */\n" + generator.dump()
    )
    # The driver passes every input (a zero vector for an absent leader): the generated reads
    # need not test each input pointer for NULL. Outputs keep their tests (NULL: not wanted).
    unchecked, count = _UNCHECKED.subn(r"arg[\1][\2]", generated)
    if count == 0 or _LEFT.search(unchecked):
        raise RuntimeError(f"CasADi's input NULL checks changed form ({count} replaced)")
    return unchecked


UNITS = 4
"""The kernels' translation units. One unit of 500 KB took gcc -O3 about 11 s on one core;
split, the compiler runs on every core (the source, and so the cache key, is the same on
every machine)."""


def _prototypes(kernels: KernelSet) -> str:
    return "\n".join(
        f"int {f.name()}(const casadi_real** arg, casadi_real** res, casadi_int* iw, "
        "casadi_real* w, int mem);"
        for f in (*kernels.all(), *kernels.stages, *kernels.deciders)
    )


def engine_sources(kernels: KernelSet | None = None) -> dict[str, str]:
    """The engine's translation units by file name (deterministic: the same text for the same
    CasADi). The follower kernels are dealt to the units in turn, so each unit gets its share
    of the large trail kernels; the driver's unit declares them all."""
    kernels = kernels or KernelSet()
    followers = (*kernels.followers, *kernels.stages, *kernels.deciders)
    groups: list[tuple[ca.Function, ...]] = [followers[k::UNITS] for k in range(UNITS)]
    groups[0] = (*groups[0], *kernels.others())
    units = {
        f"{LIBRARY}_kernels_{k}.c": _generated(group, "double", f"formation_{k}_")
        for k, group in enumerate(groups)
    }
    driver = [
        "/* The engine's driver: it calls the kernels of the other units. */",
        "#include <math.h>",
        "#define casadi_real double",
        "#define casadi_int long long int",
        _prototypes(kernels),
        kernel_defines(kernels, stages=True),
        kernel_table(kernels),
        stage_table(kernels),
        fixed_source("controller.h", "controller.c", "driver.c"),
    ]
    units[f"{LIBRARY}.c"] = "\n".join(driver)
    return units


def engine_recipe() -> Recipe:
    """The engine's units as a recipe: keyed by the files of this module and of every module of
    formation it imports (the kernels, the laws), and the engine's C files."""
    folder = resources.files("formation.control.engine")
    data = [Path(str(f)) for f in folder.iterdir() if f.name.endswith((".c", ".h"))]
    return Recipe(inputs=provenance.digest(__name__, data), make=engine_sources)


def fixed_source(*names: str) -> str:
    """The engine's hand-written C files, in order."""
    folder = resources.files("formation.control.engine")
    return "\n".join(folder.joinpath(name).read_text() for name in names)


_DEFINITION = re.compile(r"^(?:static int|CASADI_SYMBOL_EXPORT (?:int|void)) \w+\((.*)\) ?\{$")
_WORKSPACE = ("iw", "w", "mem")


def mark_unused(source: str) -> str:
    """CasADi's functions take work arrays and a memory index that the laws never use;
    ``(void)`` them so the code builds under ``-Wextra -Werror``."""
    lines = []
    for line in source.splitlines():
        lines.append(line)
        found = _DEFINITION.match(line)
        if found is not None:
            names = [p.split()[-1].lstrip("*") for p in found.group(1).split(",")]
            used = [n for n in names if n in _WORKSPACE]
            if used:
                lines.append("  " + " ".join(f"(void){n};" for n in used))
    return "\n".join(lines) + "\n"

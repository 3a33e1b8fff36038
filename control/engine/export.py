"""The embeddable follower controller (``formation codegen``): the engine's own kernels and its
per-follower control (``controller.c``), with a step API (``api.c``) and a generated header whose
fields have names, not slot numbers. What a robot runs is the text the rollout engine runs."""

import fnmatch
import hashlib
from collections.abc import Sequence
from dataclasses import dataclass
from functools import cached_property
from pathlib import Path

import casadi as ca

from formation.control.engine.kernels import KernelSet, kernel_id
from formation.control.engine.source import (
    fixed_source,
    generated_kernels,
    kernel_defines,
    memory_sizes,
    unused_marked,
)
from formation.control.engine.template import render
from formation.control.interface.header import decision_domains, shared_rules, struct_typedefs
from formation.control.interface.parameters import MAX_MAGNITUDE, describe
from formation.control.interface.public import PUBLIC_STRUCTS
from formation.control.interface.status import Status
from formation.control.laws.barrier import FILTER_PARAMS
from formation.control.laws.follower import Config, Kind, configs
from formation.control.laws.slots import NO_COMMAND, NO_LIMIT, NO_RAMP, Shared

HEADER = "formation_controller.h"
SOURCE = "formation_controller.c"
MAX_OBSTACLES = 1 << 20
MAX_NEIGHBOURS = 1 << 20
"""The most other robots one step takes (a bound on what a caller can pass, not a buffer)."""
"""The most obstacles one step takes (a bound on what a caller can pass, not a buffer)."""

MAX_COORDINATE = MAX_MAGNITUDE
"""m: the largest magnitude of a measured coordinate or angle the step takes (a scenario's)."""
MAX_TICK = 10.0
"""s: the longest control period the step takes."""
MAX_MEMORY = 1e30
"""The largest magnitude a decision may reach (timers grow; float's range is 3.4e38)."""
UNBUILT = "0" * 12
"""The build id of a header rendered before its export's id is known (the one hashed)."""


def config_name(config: Config) -> str:
    """``FORMATION_CONFIG_<LAW>[_SWITCH][_STOP][_GUARD]``."""
    parts = [config.kind.name]
    parts += [name.upper() for name in ("switch", "stop", "guard") if getattr(config, name)]
    return "FORMATION_CONFIG_" + "_".join(parts)


def config_key(config: Config) -> str:
    """What ``formation codegen --configs`` calls ``config``: its name without the prefix, in
    lower case (``l_psi_switch``)."""
    return config_name(config).removeprefix("FORMATION_CONFIG_").lower()


class UnknownConfig(ValueError):
    """``--configs`` named what matches no configuration; ``valid`` lists what would."""

    def __init__(self, names: Sequence[str]) -> None:
        self.names = tuple(names)
        self.valid = tuple(config_key(c) for c in configs())
        super().__init__(
            f"unknown configuration {', '.join(names)}; valid: {', '.join(self.valid)}, or a "
            "pattern (l_psi*: every l-psi configuration)"
        )


def chosen_configs(names: Sequence[str]) -> tuple[Config, ...]:
    """The configurations ``names`` asks for, in :func:`configs`' order: each a configuration's
    :func:`config_key` (any case) or a shell-style pattern of them (``trail*``: the trail law's
    every configuration, ``*stop*``: those with the stop hold). Raises UnknownConfig naming
    those that match none."""
    keys = {config_key(c): c for c in configs()}
    patterns = [n.strip().lower() for n in names]
    unknown = [n for n, p in zip(names, patterns, strict=True) if not fnmatch.filter(keys, p)]
    if unknown or not names:
        raise UnknownConfig(unknown or ["(none)"])
    return tuple(c for k, c in keys.items() if any(fnmatch.fnmatchcase(k, p) for p in patterns))


def missing_configs(needed: Sequence[Config], chosen: Sequence[Config]) -> str:
    """The configurations of ``needed`` that ``chosen`` lacks, as ``--configs`` takes them
    (empty: none)."""
    return ",".join(config_key(c) for c in configs() if c in needed and c not in chosen)


@dataclass(frozen=True)
class ExportedKernels(KernelSet):
    """The kernels an export holds: each chosen configuration's deciding kernel (the step always
    decides; the rollout's second to fourth RK4 stages are the engine's alone), switching's
    measure and decision. Kernel ``i`` is ``chosen[i]``'s."""

    chosen: tuple[Config, ...] = configs()

    def __post_init__(self) -> None:
        if not self.chosen or len(set(self.chosen)) != len(self.chosen):
            raise ValueError("an export holds one or more configurations, each once")

    def held(self) -> tuple[Config, ...]:
        return self.chosen

    @cached_property
    def followers(self) -> tuple[ca.Function, ...]:
        every = KernelSet().followers
        return tuple(every[kernel_id(c, True)] for c in self.chosen)

    def all(self) -> tuple[ca.Function, ...]:
        return (
            *self.followers,
            self.measure,
            self.decide,
            self.screen,
            *self.clear_screens,
            self.filter,
            self.clearance,
        )


def _shared_rows() -> str:
    return "\n".join(f" *   FORMATION_SHARED_{s.name}: {describe(s)}" for s in Shared)


def controller_header(
    kernels: ExportedKernels, real: str = "double", *, build: str = UNBUILT
) -> str:
    """``formation_controller.h``: the named slots, the exported configurations, the statuses,
    the types and the calls, linked by names carrying the export's ``build`` id
    (:func:`build_id`; ``templates/formation_controller.h.in``)."""
    config_rows = ",\n".join(f"  {config_name(c)} = {i}" for i, c in enumerate(kernels.chosen))
    # What an #ifdef can ask of an export of some configurations (an enum cannot be asked).
    config_flags = "".join(
        render("config_flag.h.in", {"NAME": config_name(c).removeprefix("FORMATION_")})
        for c in kernels.chosen
    ).rstrip("\n")
    status = ",\n".join(f"  FORMATION_{s.name} = {int(s)} /* {s.doc} */" for s in Status)
    return render(
        "formation_controller.h.in",
        {
            "REAL": real,
            "BUILD": build,
            "KERNEL_DEFINES": kernel_defines(kernels).lstrip("\n"),
            "CONFIGS": str(len(kernels.chosen)),
            "MAX_OBSTACLES": str(MAX_OBSTACLES),
            "MAX_NEIGHBOURS": str(MAX_NEIGHBOURS),
            "FILTER_PARAMS": str(FILTER_PARAMS),
            "MAX_COORDINATE": repr(MAX_COORDINATE),
            "MAX_MEMORY": repr(MAX_MEMORY),
            "MAX_TICK": repr(MAX_TICK),
            "NO_COMMAND": repr(NO_COMMAND),
            "NO_RAMP": repr(NO_RAMP),
            # float: a float's infinity, so `x == FORMATION_NO_LIMIT` holds for a float x.
            "NO_LIMIT": "INFINITY" if real == "float" else repr(NO_LIMIT),
            "SHARED_ROWS": _shared_rows(),
            "CONFIG_ROWS": config_rows,
            "CONFIG_FLAGS": config_flags,
            "STATUS_ROWS": status,
            "STRUCTS": struct_typedefs(PUBLIC_STRUCTS),
        },
    )


def _flags(values: Sequence[int]) -> str:
    return ", ".join(map(str, values))


def controller_source(kernels: ExportedKernels, real: str = "double") -> str:
    """``formation_controller.c``: the kernels, their table, the engine's per-follower control
    and the step API, one translation unit (``templates/formation_controller.c.in``). The
    kernels' types stay in it: the public header holds no CasADi type."""
    chosen = kernels.chosen
    cases = "\n".join(
        f"    case {2 * i + 1}: return {f.name()}(arg, res, iw, w, 0);"
        for i, f in enumerate(kernels.followers)
    )
    return render(
        "formation_controller.c.in",
        {
            "HEADER": HEADER,
            "CONTROLLER_TYPES": fixed_source("controller.h"),
            "SWITCHES": _flags([int(c.switch) for c in chosen]),
            "STOPS": _flags([int(c.stop) for c in chosen]),
            "GUARDS": _flags([int(c.guard) for c in chosen]),
            "DISTANCES": _flags([1 if c.kind.bearing else 2 for c in chosen]),
            "LEADERS": _flags([2 if c.kind == Kind.L_L else 1 for c in chosen]),
            "MEMORY": memory_sizes(kernels),
            "KERNELS": unused_marked(
                generated_kernels(kernels, real), [f.name() for f in kernels.all()]
            ),
            "KERNEL_CASES": cases,
            "CONTROL": shared_rules()
            + decision_domains(kernels.memory())
            + fixed_source("controller.c", "api.c"),
        },
    )


def generate_controller(
    folder: Path, real: str = "double", *, chosen: tuple[Config, ...] = configs()
) -> list[Path]:
    """Write ``formation_controller.h`` and ``.c`` into ``folder``, holding the ``chosen``
    configurations (numbered in that order)."""
    kernels = ExportedKernels(chosen=chosen)
    source = controller_source(kernels, real)
    build = build_id(controller_header(kernels, real), source)
    folder.mkdir(parents=True, exist_ok=True)
    (folder / HEADER).write_text(controller_header(kernels, real, build=build))
    (folder / SOURCE).write_text(source)
    return [folder / HEADER, folder / SOURCE]


def build_id(header: str, source: str) -> str:
    """An export's id: the first 12 hex digits of the SHA-256 of its ``header`` (rendered with
    :data:`UNBUILT`) and ``source``."""
    return hashlib.sha256((header + source).encode()).hexdigest()[: len(UNBUILT)]

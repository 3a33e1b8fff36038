"""Embeddable C of the two laws, for running them on a robot: ``formation_laws.c`` and ``.h``
in CasADi's generated-code API, an example ``main.c``, a ``Makefile`` and a ``README.md``."""

import tempfile
from importlib import resources
from pathlib import Path
from typing import Literal

import casadi as ca

from formation.control.engine.export import config_key, config_name, generate_controller
from formation.control.engine.readme_parts import readme_fields
from formation.control.engine.source import unused_marked
from formation.control.engine.template import render
from formation.control.interface.parameters import Shared, describe
from formation.control.laws.follower import Config, configs
from formation.control.laws.ll import SINGULAR_SIN_GAP, ll_function
from formation.control.laws.lpsi import lpsi_function

Real = Literal["double", "float"]
FILES = (
    "formation_laws.c",
    "formation_laws.h",
    "main.c",
    "follower.c",
    "Makefile",
    "README.md",
    "formation_controller.h",
    "formation_controller.c",
    "startup_m4.c",
    "mps2_an386.ld",
)
BUILT = (
    "example",
    "follower",
    "replay",
    "commands.csv",
    "replay_arm.elf",
    "commands_arm.csv",
    "arm_report.txt",
    "formation_controller.o",
    "formation_controller_arm.o",
)
"""What the folder's Makefile builds (``--force`` regenerates a folder that holds them)."""

TEMPLATES = {"main.c": "main.c.in", "Makefile": "Makefile.in", "follower.c": "follower.c.in"}
"""The generated files that are a template as it is (no field)."""


def readme(real: Real, chosen: tuple[Config, ...]) -> str:
    """``README.md``: the laws' calling convention, the controller's API, the exported
    configurations and the 50 Hz follower example (``follower.c``) in full."""
    return render(
        "README.md.in",
        {
            "REAL": real,
            "SINGULAR_SIN_GAP": f"{SINGULAR_SIN_GAP:g}",
            "CONFIGS": "\n".join(f"- `{config_name(c)}` (`{config_key(c)}`)" for c in chosen),
            "FOLLOWER_C": render("follower.c.in", {}).rstrip("\n"),
            "SHARED_COUNT": str(len(Shared)),
            "SHARED_TABLE": "\n".join(f"  - `{s.name}`: {describe(s)}" for s in Shared),
            **readme_fields(),
        },
    )


def generate_laws(
    folder: Path, real: Real = "double", *, chosen: tuple[Config, ...] = configs()
) -> list[Path]:
    """Write the embeddable files into ``folder``: the bare laws, the whole controller of the
    ``chosen`` configurations and what a Cortex-M4F build needs; returns their paths."""
    options = {"with_header": True, "casadi_real": real, "prefix": "formation_laws_"}
    generator = ca.CodeGenerator("formation_laws.c", options)
    generator.add(lpsi_function("formation_lpsi"))
    generator.add(ll_function("formation_ll"))
    folder = Path(folder)
    folder.mkdir(parents=True, exist_ok=True)
    with tempfile.TemporaryDirectory() as scratch:
        generator.generate(scratch + "/")
        defines = {"formation_laws.c": ("formation_lpsi", "formation_ll"), "formation_laws.h": ()}
        for name, defined in defines.items():
            written = (Path(scratch) / name).read_text()
            (folder / name).write_text(unused_marked(written, defined))
    for name, template in TEMPLATES.items():
        (folder / name).write_text(render(template, {}))
    (folder / "README.md").write_text(readme(real, chosen))
    generate_controller(folder, real, chosen=chosen)
    engine = resources.files("formation.control.engine")
    for name in ("startup_m4.c", "mps2_an386.ld"):
        (folder / name).write_text(engine.joinpath(name).read_text())
    return [folder / name for name in FILES]

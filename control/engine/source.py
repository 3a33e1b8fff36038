"""The engine's C source, one translation unit: the CasADi-generated kernels, a generated table
that calls a follower kernel by its id (a ``switch``, so gcc can inline the kernels), and the
fixed driver (``driver.c``). It depends on no formation: built once per machine and CasADi
version, then found in the compile cache by the hash of this text."""

import re
import tempfile
from importlib import resources
from pathlib import Path

import casadi as ca
from formation.control.engine.divergence import MAX_DISTANCE_M, MAX_SPEED, MAX_TURN_RATE
from formation.control.engine.kernels import KernelSet
from formation.control.laws.sensing import NOISE_PER_LEADER, SLOTS
from formation.control.laws.slots import DECISIONS, DESIRED, OBSTACLE, Decision, Shared

LIBRARY = "formation_engine"
SYMBOLS = ("formation_engine_exact", "formation_engine_sampled", "formation_engine_version")
VERSION = 2
"""The driver's ABI version, checked on load."""


_UNCHECKED = re.compile(r"arg\[(\d+)\]\? arg\[\1\]\[(\d+)\] : 0")


def _dispatch(kernels: KernelSet) -> str:
    cases = "\n".join(
        f"    case {i}: return {f.name()}(arg, res, iw, w, 0);"
        for i, f in enumerate(kernels.followers)
    )
    sizes = [
        (max(int(f.sz_arg()) for f in kernels.all()), "ARG"),
        (max(int(f.sz_res()) for f in kernels.all()), "RES"),
        (max(int(f.sz_iw()) for f in kernels.all()), "IW"),
        (max(int(f.sz_w()) for f in kernels.all()), "W"),
    ]
    defines = "\n".join(f"#define FORMATION_SZ_{name} {max(size, 1)}" for size, name in sizes)
    return f"""
/* Generated: the follower kernels by id, and the kernels' largest work sizes. */
{defines}
#define FORMATION_KERNELS {len(kernels.followers)}
#define FORMATION_VERSION {VERSION}
#define FORMATION_DECISIONS {DECISIONS}
#define FORMATION_OBSTACLE {OBSTACLE}
#define FORMATION_DESIRED {DESIRED}
#define FORMATION_MODE_SLOT {int(Decision.MODE)}
#define FORMATION_NOISE {SLOTS * NOISE_PER_LEADER}
#define FORMATION_NOISE_PER_LEADER {NOISE_PER_LEADER}
#define FORMATION_SHARED_ENTER {int(Shared.ENTER)}
#define FORMATION_MAX_DISTANCE {MAX_DISTANCE_M!r}
#define FORMATION_MAX_SPEED {MAX_SPEED!r}
#define FORMATION_MAX_TURN_RATE {MAX_TURN_RATE!r}

static int formation_follower(long long id, const casadi_real** arg, casadi_real** res,
    casadi_int* iw, casadi_real* w) {{
  switch (id) {{
{cases}
    default: return -1;
  }}
}}
"""


def engine_source(kernels: KernelSet | None = None) -> str:
    """The whole translation unit (deterministic: the same text for the same CasADi)."""
    kernels = kernels or KernelSet()
    generator = ca.CodeGenerator(f"{LIBRARY}.c", {"prefix": "formation_", "with_header": False})
    for f in kernels.all():
        generator.add(f)
    with tempfile.TemporaryDirectory() as folder:
        generated = Path(generator.generate(folder + "/")).read_text()
    # The driver passes every input (a zero vector for an absent leader): the generated reads
    # need not test each input pointer for NULL. Outputs keep their tests (NULL: not wanted).
    generated = _UNCHECKED.sub(r"arg[\1][\2]", generated)
    driver = resources.files("formation.control.engine").joinpath("driver.c").read_text()
    return generated + _dispatch(kernels) + "\n" + driver

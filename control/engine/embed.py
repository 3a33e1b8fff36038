"""Embeddable C of the two laws, for running them on a robot: ``formation_laws.c`` and ``.h``
in CasADi's generated-code API, an example ``main.c``, a ``Makefile`` and a ``README.md``."""

import tempfile
from importlib import resources
from pathlib import Path
from typing import Literal

import casadi as ca

from formation.control.engine.export import generate_controller
from formation.control.engine.source import mark_unused
from formation.control.laws.ll import SINGULAR_SIN_GAP, ll_function
from formation.control.laws.lpsi import lpsi_function

Real = Literal["double", "float"]
FILES = (
    "formation_laws.c",
    "formation_laws.h",
    "main.c",
    "Makefile",
    "README.md",
    "formation_controller.h",
    "formation_controller.c",
    "startup_m4.c",
    "mps2_an386.ld",
)
BUILT = (
    "example",
    "replay",
    "commands.csv",
    "replay_arm.elf",
    "commands_arm.csv",
    "arm_report.txt",
    "formation_controller.o",
    "formation_controller_arm.o",
)
"""What the folder's Makefile builds (``--force`` regenerates a folder that holds them)."""

MAIN_C = """\
/* Calls both laws once and prints their commands. Build with `make`, run `./example`. */
#include <stdio.h>
#include "formation_laws.h"

static int call(int (*law)(const casadi_real**, casadi_real**, casadi_int*, casadi_real*, int),
                int (*work)(casadi_int*, casadi_int*, casadi_int*, casadi_int*),
                const casadi_real** arg, casadi_real** res) {
  casadi_int n_arg, n_res, n_iw, n_w;
  casadi_int iw[64];
  casadi_real w[512];
  work(&n_arg, &n_res, &n_iw, &n_w);
  if (n_iw > 64 || n_w > 512) return 1;
  return law(arg, res, iw, w, 0);
}

int main(void) {
  /* l-psi: follower R2 holds l = 1 m, psi = 2.4 rad behind R1 driving at 1 m/s, 0.2 rad/s. */
  const casadi_real pose[3] = {-0.8, 0.7, 0.1}, leader[3] = {0.0, 0.0, 0.0};
  const casadi_real leader_velocity[2] = {1.0, 0.2}, desired[2] = {1.0, 2.4};
  const casadi_real params[3] = {0.1, 2.0, 2.0}; /* d [m], alpha1, alpha2 [1/s] */
  const casadi_real* lpsi_arg[5] = {pose, leader, leader_velocity, desired, params};
  casadi_real velocity[2], sin_gap;
  casadi_real* lpsi_res[1] = {velocity};
  if (call(formation_lpsi, formation_lpsi_work, lpsi_arg, lpsi_res)) return 1;
  printf("l-psi: v = %.6f m/s, w = %.6f rad/s\\n", (double)velocity[0], (double)velocity[1]);

  /* l-l: R4 holds 1 m from R2 and from R3, both driving at 1 m/s. */
  {
    const casadi_real me[3] = {-1.7, 0.05, 0.0};
    const casadi_real one[3] = {-0.84, 0.68, 0.0}, two[3] = {-0.84, -0.68, 0.0};
    const casadi_real v_one[2] = {1.0, 0.0}, v_two[2] = {1.0, 0.0}, lengths[2] = {1.0, 1.0};
    const casadi_real* ll_arg[7] = {me, one, v_one, two, v_two, lengths, params};
    casadi_real* ll_res[2] = {velocity, &sin_gap};
    if (call(formation_ll, formation_ll_work, ll_arg, ll_res)) return 1;
    printf("l-l:   v = %.6f m/s, w = %.6f rad/s, sin(gamma1 - gamma2) = %.6f\\n",
           (double)velocity[0], (double)velocity[1], (double)sin_gap);
  }
  return 0;
}
"""

MAKEFILE = """\
CC ?= cc
CFLAGS ?= -std=c99 -Wall -Wextra -Wpedantic -O2
# No fused multiply-adds: the controller computes what the simulation computed.
EXACT = -ffp-contract=off
ARM_CC ?= arm-none-eabi-gcc
ARM_SIZE ?= arm-none-eabi-size
QEMU ?= qemu-system-arm
ARM_FLAGS = -mcpu=cortex-m4 -mthumb -mfloat-abi=hard -mfpu=fpv4-sp-d16 -std=c99 -Wall -Wextra -O2
CONTROLLER = formation_controller.c formation_controller.h

example: main.c formation_laws.c formation_laws.h
\t$(CC) $(CFLAGS) -o $@ main.c formation_laws.c -lm

# `formation codegen --scenario NAME` writes replay.c, replay_data.h and measurements.bin.
replay: replay.c replay_data.h formation_controller.o
\t$(CC) $(CFLAGS) $(EXACT) -o $@ replay.c formation_controller.o -lm

# The controller compiled once per target: a new recording relinks, it does not recompile.
formation_controller.o: $(CONTROLLER)
\t$(CC) $(CFLAGS) $(EXACT) -c -o $@ formation_controller.c

formation_controller_arm.o: $(CONTROLLER)
\t$(ARM_CC) $(ARM_FLAGS) $(EXACT) -c -o $@ formation_controller.c

replay_arm.elf: replay.c replay_data.h formation_controller_arm.o startup_m4.c mps2_an386.ld
\t$(ARM_CC) $(ARM_FLAGS) $(EXACT) -DREPLAY_M4F -DREPLAY_CLOCK -DREPLAY_NO_MAIN \\
\t  '-DREPLAY_OUT="commands_arm.csv"' -T mps2_an386.ld -nostartfiles --specs=rdimon.specs \\
\t  -o $@ replay.c formation_controller_arm.o startup_m4.c -lm

# The replay on a Cortex-M4F under QEMU: commands_arm.csv, and arm_report.txt with the code
# size, the stack's high-water mark, the instructions per follower step and how far the
# commands are from expected.csv; it fails as the replay does.
arm: replay_arm.elf measurements.bin
\t$(ARM_SIZE) formation_controller_arm.o replay_arm.elf > arm_report.txt
\t$(QEMU) -M mps2-an386 -nographic -monitor none -serial none \\
\t  -semihosting-config enable=on,target=native -icount shift=0 \\
\t  -kernel replay_arm.elf >> arm_report.txt; status=$$?; cat arm_report.txt; exit $$status

clean:
\trm -f example replay commands.csv replay_arm.elf commands_arm.csv arm_report.txt \\
\t  formation_controller.o formation_controller_arm.o
"""

README = """\
# formation_laws: the l–ψ and l–l formation laws in C

Generated by `formation codegen` from the symbolic laws of the `formation` toolkit
(Desai, Ostrowski & Kumar, ICRA 1998). Plain C99, no dependencies but `libm`;
`casadi_real` is `{real}`. `make && ./example` builds and runs `main.c`.

## Calling convention

CasADi's generated-code API. Each function takes an array of input pointers, an array of
output pointers, and integer and real work arrays whose sizes `name_work(&n_arg, &n_res,
&n_iw, &n_w)` reports; it returns 0 on success:

    int formation_lpsi(const casadi_real** arg, casadi_real** res,
                       casadi_int* iw, casadi_real* w, int mem);

`name_n_in()`, `name_n_out()`, `name_sparsity_in(i)` and `name_sparsity_out(i)` describe the
arguments (all dense column vectors). Pass `mem = 0`.

### `formation_lpsi`: hold distance and bearing to one leader

| input | size | meaning |
| --- | --- | --- |
| 0 `pose` | 3 | follower `[x, y, θ]` |
| 1 `leader_pose` | 3 | leader `[x, y, θ]` |
| 2 `leader_velocity` | 2 | leader `[v, ω]` |
| 3 `desired` | 2 | `[l_d, ψ_d]` |
| 4 `params` | 3 | `[d, α1, α2]` |

Output 0 `velocity` (2): the follower's command `[v, ω]`.

### `formation_ll`: hold distances to two leaders

| input | size | meaning |
| --- | --- | --- |
| 0 `pose` | 3 | follower `[x, y, θ]` |
| 1 `leader1_pose`, 2 `leader1_velocity` | 3, 2 | first leader `[x, y, θ]`, `[v, ω]` |
| 3 `leader2_pose`, 4 `leader2_velocity` | 3, 2 | second leader |
| 5 `desired` | 2 | `[l1_d, l2_d]` |
| 6 `params` | 3 | `[d, α1, α2]` |

Output 0 `velocity` (2): `[v, ω]`. Output 1 `sin_gap` (1): `sin(γ1 − γ2)`, see below.
For an obstacle, pass its centre as a leader at rest (velocity `[0, 0]`, any heading) and
its radius plus the wanted clearance as that distance.

## Units and conventions

SI units, angles in radians, poses `[x, y, θ]` of the axle centre, velocities `[v, ω]` at the
axle centre. `d` is the castor offset: a robot's castor is `p + d (cos θ, sin θ)`. Distances run
from a leader's **axle centre** to the follower's **castor**. The bearing ψ is the castor's
direction in the leader's frame: the castor sits at `p_L + l (cos(θ_L + ψ), sin(θ_L + ψ))`, so
`ψ = π` is straight behind the leader, `ψ > 0` to its left. Bearing errors are wrapped to
(−π, π]. Gains `α1`, `α2` are in 1/s: the shape errors decay as `exp(−α t)`.

## The singular configuration of l–l

The l–l law divides by `sin(γ1 − γ2)`, which vanishes when the follower's castor lies on the
line through both leaders: there the two distances cannot be steered independently. The law
guards the division (|sin| ≥ {eps:g}) so the numbers stay finite, and returns `sin_gap` so the
caller can see it coming: when |sin_gap| gets small, hold the formation away from that line
(keep the leaders closer than `l1_d + l2_d`) or switch the follower to l–ψ on one leader.
The l–ψ law has no singularity for `l > 0`.
"""


CONTROLLER = """
## The whole controller: what the simulation ran

`formation_controller.h` and `.c` are the controller that `formation run` simulates, not only
the laws: the same generated kernels and the same per-follower C the rollout engine runs
(obstacle switching and its hysteresis, the ramp back after a switch, the leader-stop hold,
the l–l singular fallback, saturation, the shape rate fed forward and the acceleration
limits). One call a control tick a follower:

    formation_follower f = {{FORMATION_CONFIG_L_PSI, {{d, alpha1, alpha2}}, {{0}}, {{...}}, tick}};
    formation_state s;
    formation_controller_init(&f, l_desired, &s);
    /* every tick: */
    formation_controller_step(&f, &s, &measurement, command);  /* command = [v, w] */

`formation_follower.shared` holds the limits and thresholds by name
(`FORMATION_SHARED_V_MAX`, `..._A_MAX`, `..._ENTER`, ...; an absent limit is
`FORMATION_NO_LIMIT`); `formation_state` carries everything kept from tick to tick. A
measurement holds the follower's pose, its leaders' poses and velocities (all in one frame:
the follower's own works), its desired shape `[a, b, ȧ, ḃ]` and the obstacles
(`FORMATION_OBSTACLE_*` rows). Every call checks its arguments and returns
`FORMATION_OK` or a `FORMATION_ERROR_*`. Build it with `-ffp-contract=off` to compute, bit for
bit, what the simulation computed.

`formation codegen --scenario NAME` adds a replay of NAME's rollout: `make replay && ./replay`
checks `measurements.bin` whole (its header, size, CRC-32 and finite numbers), feeds each tick's
recorded measurements to the controller, writes `commands.csv` (`t, robot, v, w`) and says how
far it is from `expected.csv`, the simulation's commands: the rows compared, the largest
difference and the bound (`REPLAY_BOUND_*` in `replay_data.h`). It exits 0 within the bound, 1
beyond it, 2 for a recording it refuses. `make arm` builds the same replay for a Cortex-M4F and
runs it under `qemu-system-arm` (mps2-an386, semihosting): `commands_arm.csv` and
`arm_report.txt` (code size, stack, instructions per follower step, the comparison).
"""


def generate_laws(folder: Path, real: Real = "double") -> list[Path]:
    """Write the embeddable files into ``folder``: the bare laws, the whole controller and
    what a Cortex-M4F build needs; returns their paths."""
    options = {"with_header": True, "casadi_real": real, "prefix": "formation_laws_"}
    generator = ca.CodeGenerator("formation_laws.c", options)
    generator.add(lpsi_function("formation_lpsi"))
    generator.add(ll_function("formation_ll"))
    folder = Path(folder)
    folder.mkdir(parents=True, exist_ok=True)
    with tempfile.TemporaryDirectory() as scratch:
        generator.generate(scratch + "/")
        for name in ("formation_laws.c", "formation_laws.h"):
            (folder / name).write_text(mark_unused((Path(scratch) / name).read_text()))
    (folder / "main.c").write_text(MAIN_C)
    (folder / "Makefile").write_text(MAKEFILE)
    (folder / "README.md").write_text(README.format(real=real, eps=SINGULAR_SIN_GAP) + CONTROLLER)
    generate_controller(folder, real)
    engine = resources.files("formation.control.engine")
    for name in ("startup_m4.c", "mps2_an386.ld"):
        (folder / name).write_text(engine.joinpath(name).read_text())
    return [folder / name for name in FILES]

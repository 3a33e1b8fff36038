"""The embeddable follower controller (``formation codegen``): the engine's own kernels and its
per-follower control (``controller.c``), with a step API (``api.c``) and a generated header whose
fields have names, not slot numbers. What a robot runs is the text the rollout engine runs."""

from pathlib import Path

from formation.control.engine.kernels import KernelSet
from formation.control.engine.source import (
    fixed_source,
    generated_kernels,
    kernel_defines,
    kernel_table,
    mark_unused,
)
from formation.control.laws.barrier import FILTER_PARAMS
from formation.control.laws.follower import Config, Kind, configs
from formation.control.laws.slots import NO_COMMAND, NO_LIMIT, NO_RAMP, Shared

HEADER = "formation_controller.h"
SOURCE = "formation_controller.c"
MAX_OBSTACLES = 1 << 20
"""The most obstacles one step takes (a bound on what a caller can pass, not a buffer)."""
MAX_NEIGHBOURS = 1 << 20
"""The most other robots one step takes (likewise)."""

_STATUS = (
    ("OK", "the command was computed and the state advanced"),
    ("ERROR_NULL", "a pointer argument is NULL"),
    ("ERROR_CONFIG", "config is not a FORMATION_CONFIG_* value"),
    ("ERROR_TICK", "tick is not in (0, FORMATION_MAX_TICK] seconds"),
    ("ERROR_NUMBER", "gains, own_obstacle or held is not finite or out of range, or d <= 0"),
    ("ERROR_OBSTACLES", "obstacle_count is out of range or obstacles is NULL"),
    ("ERROR_KERNEL", "a kernel failed"),
    ("ERROR_PARAMETER", "a shared[] number is not finite or the limits or thresholds disagree"),
    ("ERROR_MEASUREMENT", "a measured number is not finite or out of sane bounds"),
    ("ERROR_COMMAND", "the command would leave sane bounds; nothing was changed"),
    ("ERROR_STATE", "the state holds a non-finite number: it was not made by init and step"),
    ("ERROR_NEIGHBOURS", "neighbour_count is out of range or neighbours is NULL"),
)
"""Appended only: a status keeps its number. Every status but OK leaves the state as it was."""

MAX_COORDINATE = 1e9
"""m: the largest magnitude of a measured coordinate or angle the step takes."""
MAX_TICK = 10.0
"""s: the longest control period the step takes."""
MAX_MEMORY = 1e30
"""The largest magnitude a decision may reach (timers grow; float's range is 3.4e38)."""

_SHARED_MEANING = {
    Shared.V_MAX: "m/s, > 0: forward speed limit (FORMATION_NO_LIMIT: none)",
    Shared.W_MAX: "rad/s, > 0: turn-rate limit, both ways (FORMATION_NO_LIMIT: none)",
    Shared.ENTER: "m, switching: the obstacle measure below which the obstacle law starts",
    Shared.EXIT: "m, switching: the measure above which it ends, > ENTER",
    Shared.STOP_SPEED: "m/s, stop hold: a leader slower than this is stopped, > 0",
    Shared.DWELL: "s, stop hold: how long it must stay that slow, > 0",
    Shared.SINGULAR_ENTER: "l-l guard: |sin(gamma1 - gamma2)| below which l-psi takes over",
    Shared.SINGULAR_EXIT: "l-l guard: the value above which l-l resumes, in (ENTER, 1)",
    Shared.CLEARANCE: "m, switching: the clearance held from the obstacle, > EXIT",
    Shared.RAMP_RATE: "m/s, switching: the peak rate of the ramp back, > 0",
    Shared.RAMP_MIN: "s, switching: the shortest ramp back, > 0",
    Shared.RADIUS: "m, >= 0: the robots' radius",
    Shared.BODY: "switching: 1 measures the body as well as the castor, 0 the castor only",
    Shared.V_MIN: "m/s, <= 0: reverse speed limit (-FORMATION_NO_LIMIT: none)",
    Shared.A_MAX: "m/s^2, > 0: acceleration limit (FORMATION_NO_LIMIT: none)",
    Shared.ALPHA_MAX: "rad/s^2, > 0: angular acceleration limit (FORMATION_NO_LIMIT: none)",
}
"""Each shared[] number's unit and rule, as the step checks it (thresholds only where the
configuration uses them)."""

_TYPES = """
/* One follower, fixed over a run. */
typedef struct {
  int config;                                   /* FORMATION_CONFIG_*: its law and decisions */
  casadi_real gains[3];                         /* [d (m), alpha1, alpha2 (1/s)] */
  casadi_real own_obstacle[FORMATION_OBSTACLE]; /* the l-obstacle law's obstacle */
  casadi_real shared[FORMATION_SHARED];         /* FORMATION_SHARED_*: limits, thresholds */
  casadi_real tick;                             /* s: the control period */
  /* FORMATION_FILTER_*: the safety filter (all 0: off; ENABLED 1: on, MARGIN >= 0 m,
   * GAIN > 0 1/s, PROJECTION > 0 m, RANGE > 0 m or FORMATION_NO_LIMIT, TURN > 0 m) */
  casadi_real filter[FORMATION_FILTER_PARAMS];
} formation_follower;

/* Its persistent state: the decisions held from tick to tick (switching's mode and hysteresis,
 * the obstacle held, the ramp back, the stop hold, the singular fallback, the last command),
 * and what the last tick reported. A failed call leaves it as it was. */
typedef struct {
  casadi_real decisions[FORMATION_DECISIONS];   /* FORMATION_DECISION_* */
  casadi_real sin_gap;                          /* l-l: sin(gamma1 - gamma2); 0 otherwise */
  casadi_real mode;                             /* FORMATION_MODE_* the law ran */
  casadi_real obstacle;                         /* the obstacle index used, -1: none */
} formation_state;

/* What it measures at a tick, all poses [x, y, theta] in one frame (its own will do). */
typedef struct {
  casadi_real pose[3];                /* its own */
  casadi_real leader_pose[2][3];      /* its leaders' (the second: zeros unless l-l) */
  casadi_real leader_velocity[2][2];  /* their [v, w] */
  casadi_real desired[FORMATION_DESIRED]; /* [a, b, da/dt, db/dt]: shape and its rate */
  const casadi_real* obstacles;       /* (obstacle_count, FORMATION_OBSTACLE) */
  int obstacle_count;
  /* For the safety filter: every other robot it senses, [x, y, theta, v, w] (its pose and
   * the command it last applied), and the obstacles one tick before (NULL: taken as still). */
  const casadi_real* neighbours;      /* (neighbour_count, FORMATION_OTHER) */
  int neighbour_count;
  const casadi_real* obstacles_before; /* (obstacle_count, FORMATION_OBSTACLE) or NULL */
} formation_measurement;

/* Set up (or reset) `s` for follower `f`, holding the distance `held` (m, its desired l) when
 * it switches; checks `f` as a step does. */
int formation_controller_init(const formation_follower* f, casadi_real held,
    formation_state* s);

/* One control tick: `command` = [v (m/s), w (rad/s)], saturated and within the acceleration
 * limits since the last tick; returns FORMATION_OK or a FORMATION_ERROR_*, which leaves `s`
 * and `command` as they were (hold or stop the robot: the controller has no command for it). */
int formation_controller_step(const formation_follower* f, formation_state* s,
    const formation_measurement* m, casadi_real command[2]);
"""


def config_name(config: Config) -> str:
    """``FORMATION_CONFIG_<LAW>[_SWITCH][_STOP][_GUARD]``."""
    parts = [config.kind.name]
    parts += [name.upper() for name in ("switch", "stop", "guard") if getattr(config, name)]
    return "FORMATION_CONFIG_" + "_".join(parts)


def _table(name: str, values: "list[int]") -> str:
    return f"static const int {name}[FORMATION_CONFIGS] = {{{', '.join(map(str, values))}}};"


def _shared_doc() -> str:
    rows = "\n".join(f" *   FORMATION_SHARED_{s.name}: {_SHARED_MEANING[s]}" for s in Shared)
    return f"/* shared[]: what each number is.\n{rows}\n */"


def controller_header(kernels: KernelSet, real: str = "double") -> str:
    """``formation_controller.h``: the named slots, the types and the two calls."""
    known = configs()
    config_rows = ",\n".join(f"  {config_name(c)} = {i}" for i, c in enumerate(known))
    status = ",\n".join(f"  FORMATION_{n} = {i} /* {why} */" for i, (n, why) in enumerate(_STATUS))
    parts = [
        "/* Generated by `formation codegen`: the embeddable follower controller. */",
        "#ifndef FORMATION_CONTROLLER_H",
        "#define FORMATION_CONTROLLER_H",
        "#if defined(__FAST_MATH__) && !defined(FORMATION_ALLOW_FAST_MATH)",
        '#error "-ffast-math changes what was simulated; build without it (the input checks '
        'survive it: define FORMATION_ALLOW_FAST_MATH to build anyway)"',
        "#endif",
        f"#ifndef casadi_real\n#define casadi_real {real}\n#endif",
        "#ifndef casadi_int\n#define casadi_int long long int\n#endif",
        kernel_defines(kernels),
        f"#define FORMATION_CONFIGS {len(known)}",
        f"#define FORMATION_MAX_OBSTACLES {MAX_OBSTACLES}",
        f"#define FORMATION_MAX_NEIGHBOURS {MAX_NEIGHBOURS}",
        "#define FORMATION_OTHER 5",
        f"#define FORMATION_FILTER_PARAMS {FILTER_PARAMS}",
        f"#define FORMATION_MAX_COORDINATE {MAX_COORDINATE!r}",
        f"#define FORMATION_MAX_MEMORY {MAX_MEMORY!r}",
        f"#define FORMATION_MAX_TICK {MAX_TICK!r}",
        f"#define FORMATION_NO_COMMAND {NO_COMMAND!r}",
        f"#define FORMATION_NO_RAMP {NO_RAMP!r}",
        f"#define FORMATION_NO_LIMIT {NO_LIMIT!r} /* an absent limit (inf in float) */",
        _shared_doc(),
        f"/* The follower configurations: a law and the decisions it carries. */\nenum {{\n"
        f"{config_rows}\n}};",
        f"/* Status codes. */\nenum {{\n{status}\n}};",
        '#ifdef __cplusplus\nextern "C" {\n#endif',
        _TYPES,
        "#ifdef __cplusplus\n}\n#endif",
        "#endif",
    ]
    return "\n".join(parts) + "\n"


def _config_tables() -> str:
    known = configs()
    return "\n".join(
        [
            _table("formation_config_switches", [int(c.switch) for c in known]),
            _table("formation_config_stops", [int(c.stop) for c in known]),
            _table("formation_config_guards", [int(c.guard) for c in known]),
            _table("formation_config_leaders", [2 if c.kind == Kind.L_L else 1 for c in known]),
        ]
    )


def controller_source(kernels: KernelSet, real: str = "double") -> str:
    """``formation_controller.c``: the kernels, their table, the engine's per-follower control
    and the step API, one translation unit. The kernels' types stay in it: the public header
    holds no CasADi type."""
    return "\n".join(
        [
            f'#include "{HEADER}"',
            fixed_source("controller.h"),
            _config_tables(),
            mark_unused(generated_kernels(kernels, real)),
            kernel_table(kernels),
            fixed_source("controller.c", "api.c"),
        ]
    )


def generate_controller(folder: Path, real: str = "double") -> list[Path]:
    """Write ``formation_controller.h`` and ``.c`` into ``folder``."""
    kernels = KernelSet()
    folder.mkdir(parents=True, exist_ok=True)
    (folder / HEADER).write_text(controller_header(kernels, real))
    (folder / SOURCE).write_text(controller_source(kernels, real))
    return [folder / HEADER, folder / SOURCE]

"""One follower's whole control for one step, symbolic: its law, switched to the obstacle law
near an obstacle, the safety guards, and saturation.

A follower is described by its :class:`Config`: the law it runs and which decisions it carries
(obstacle switching, the leader-stop hold, the l–l singular fallback). Its decisions are six
numbers (:class:`Decision`), held over a step: they are made at the step's start (``decide``)
and read unchanged at the other RK4 stages. Obstacle switching's own decision (which obstacle,
the distance held) is made before this function runs, among all obstacles
(:func:`formation.control.laws.switching.measure` and :func:`~.switching.decide`), so that this
function sees one obstacle only: the one the follower's mode names."""

import enum
from dataclasses import dataclass

import casadi as ca
from formation.control.laws.ll import ll_control, ll_obstacle_control
from formation.control.laws.lpsi import lpsi_control, lpsi_shape
from formation.control.laws.safety import (
    fallback_shape,
    hold_control,
    place_sine,
    singular_transition,
    stop_transition,
)
from formation.control.model.modes import Mode


class Kind(enum.IntEnum):
    """The law a follower is given."""

    L_PSI = 0
    L_L = 1
    L_OBSTACLE = 2

    @property
    def mode(self) -> Mode:
        return (Mode.L_PSI, Mode.L_L, Mode.L_OBSTACLE)[self]


class Decision(enum.IntEnum):
    """A follower's decisions, in its six slots: the switching mode (0: its law, j + 1: the
    obstacle law on obstacle j) and the leader distance held there, the stop flag and the
    slow-leader timer (s), the singular fallback flag (0, or l–ψ on leader 1 or 2) and side."""

    MODE = 0
    HELD = 1
    STOP = 2
    TIMER = 3
    FLAG = 4
    SIDE = 5


DECISIONS = len(Decision)


class Shared(enum.IntEnum):
    """The numbers every follower shares: limits, switching and safety thresholds."""

    V_MAX = 0
    W_MAX = 1
    ENTER = 2
    EXIT = 3
    STOP_SPEED = 4
    DWELL = 5
    SINGULAR_ENTER = 6
    SINGULAR_EXIT = 7
    CLEARANCE = 8


SHARED = len(Shared)


@dataclass(frozen=True)
class Config:
    """What a follower runs: its law and its decisions (switching only for l–ψ, the singular
    fallback only for l–l or a switching l–ψ follower)."""

    kind: Kind
    switch: bool = False
    stop: bool = False
    guard: bool = False


def configs() -> tuple[Config, ...]:
    """Every valid configuration, in a fixed order (their index is the kernel's id)."""
    found = []
    for kind in Kind:
        for switch in (False, True):
            for stop in (False, True):
                for guard in (False, True):
                    valid_switch = not switch or kind == Kind.L_PSI
                    valid_guard = not guard or kind == Kind.L_L or switch
                    if valid_switch and valid_guard:
                        found.append(Config(kind, switch, stop, guard))
    return tuple(found)


@dataclass(frozen=True)
class Inputs:
    """A follower's inputs: its pose (3), its leaders' poses (two of 3; the second unused
    unless l–l) and velocities (two of 2), its desired shape (2), ``gains = [d, α1, α2]``, the
    obstacle its law uses (``[x, y, radius]``: its own for the obstacle law, the one its mode
    names when switched, zeros otherwise), the shared numbers (:class:`Shared`), its decisions
    (6; switching's already made this step) and the step's length ``h``."""

    pose: ca.SX
    leaders: tuple[ca.SX, ca.SX]
    velocities: tuple[ca.SX, ca.SX]
    desired: ca.SX
    gains: ca.SX
    obstacle: ca.SX
    shared: ca.SX
    prior: ca.SX
    h: ca.SX


@dataclass(frozen=True)
class Output:
    """The saturated ``[v, ω]``, the l–l determinant sin(γ1 − γ2) (0 without one), the
    decisions (6), and the :class:`Mode` code run and the obstacle index used (−1: none)."""

    velocity: ca.SX
    sin_gap: ca.SX
    decided: ca.SX
    mode: ca.SX
    obstacle: ca.SX


def follower_control(config: Config, decide: bool, x: Inputs) -> Output:
    """One follower's control (see the module's docstring)."""
    prior = [x.prior[k] for k in range(DECISIONS)]
    decided = list(prior)
    leader, heard = x.leaders[0], x.velocities[0]
    code: ca.SX = ca.SX(float(config.kind.mode))
    used: ca.SX = ca.SX(-1.0)
    gap: ca.SX = ca.SX(0.0)
    hold_distance: ca.SX = x.desired[0]
    speed = heard[0]
    if config.kind == Kind.L_PSI:
        u = lpsi_control(x.pose, leader, heard, x.desired, x.gains)
        if config.switch:
            u, gap, hold_distance, code, used = _switched(config, decide, x, u, decided)
    elif config.kind == Kind.L_L:
        u, gap = ll_control(
            x.pose, leader, heard, x.leaders[1], x.velocities[1], x.desired, x.gains
        )
        if config.guard:
            u = _fallback(decide, x, u, gap, decided, x.leaders, x.velocities, x.desired)
        speed = ca.fmin(heard[0], x.velocities[1][0])
    else:
        u, gap = ll_obstacle_control(x.pose, leader, heard, x.obstacle, x.desired, x.gains)
    if config.guard:
        code = ca.if_else(decided[Decision.FLAG] > 0.5, float(Mode.L_PSI), code)
    if config.stop:
        held, timer = prior[Decision.STOP], prior[Decision.TIMER]
        if decide:
            thresholds = x.shared[Shared.STOP_SPEED : Shared.DWELL + 1]
            held, timer = stop_transition(held, timer, speed, thresholds, x.h)
        decided[Decision.STOP], decided[Decision.TIMER] = held, timer
        stopped = held > 0.5
        u = ca.if_else(stopped, hold_control(x.pose, leader, hold_distance, x.gains), u)
        code = ca.if_else(stopped, float(Mode.HOLD), code)
        used = ca.if_else(stopped, -1.0, used)
    v_max, w_max = x.shared[Shared.V_MAX], x.shared[Shared.W_MAX]
    saturated = ca.vertcat(
        ca.fmax(-v_max, ca.fmin(v_max, u[0])), ca.fmax(-w_max, ca.fmin(w_max, u[1]))
    )
    return Output(saturated, gap, ca.vertcat(*decided), code, used)


def _switched(
    config: Config, decide: bool, x: Inputs, u: ca.SX, decided: list[ca.SX]
) -> tuple[ca.SX, ca.SX, ca.SX, ca.SX, ca.SX]:
    """An l–ψ follower's control switched to the obstacle law in mode > 0, its determinant,
    the leader distance a hold restores, its mode code and the obstacle index."""
    mode, held = decided[Decision.MODE], decided[Decision.HELD]
    switched = mode > 0
    clearance = x.shared[Shared.CLEARANCE]
    leader, heard = x.leaders[0], x.velocities[0]
    u_obstacle, obstacle_gap = ll_obstacle_control(
        x.pose, leader, heard, x.obstacle, ca.vertcat(held, clearance), x.gains
    )
    u = ca.if_else(switched, u_obstacle, u)
    gap = ca.if_else(switched, obstacle_gap, 0.0)
    if config.guard:
        centre = ca.vertcat(x.obstacle[0], x.obstacle[1], 0)
        wanted = ca.vertcat(held, clearance + x.obstacle[2])
        u = _fallback(
            decide,
            x,
            u,
            gap,
            decided,
            (leader, centre),
            (heard, ca.SX.zeros(2)),
            wanted,
            active=switched,
        )
    code = ca.if_else(mode > 0.5, float(Mode.L_OBSTACLE), float(Mode.L_PSI))
    used = ca.if_else(mode > 0.5, mode - 1, -1.0)
    return u, gap, ca.if_else(switched, held, x.desired[0]), code, used


def _fallback(
    decide: bool,
    x: Inputs,
    u: ca.SX,
    sin_gap: ca.SX,
    decided: list[ca.SX],
    leaders: tuple[ca.SX, ca.SX],
    velocities: tuple[ca.SX, ca.SX],
    wanted: ca.SX,
    active: ca.SX | None = None,
) -> ca.SX:
    """The l–l control ``u``, or l–ψ on the nearer leader near the singular configuration;
    writes the fallback's ``[flag, side]`` into ``decided``. ``active`` given, the second
    leader is an obstacle (a static pose of zero heading): the fallback is on the first leader
    and only while ``active`` (the obstacle law runs)."""
    flag, side = decided[Decision.FLAG], decided[Decision.SIDE]
    exit_threshold = x.shared[Shared.SINGULAR_EXIT]
    if decide:
        l1, _, _ = lpsi_shape(x.pose, leaders[0], x.gains[0])
        l2, _, _ = lpsi_shape(x.pose, leaders[1], x.gains[0])
        place_sin = place_sine(*leaders, wanted)
        if active is not None:
            l1, l2 = ca.SX(0.0), ca.SX(1.0)
        thresholds = x.shared[Shared.SINGULAR_ENTER : Shared.SINGULAR_EXIT + 1]
        flag, side = singular_transition(flag, side, sin_gap, place_sin, (l1, l2), thresholds)
        if active is not None:
            flag = ca.if_else(active, flag, 0)
    decided[Decision.FLAG], decided[Decision.SIDE] = flag, side
    shape = fallback_shape(*leaders, wanted, flag, side, exit_threshold)
    second = flag > 1.5
    near = ca.if_else(second, leaders[1], leaders[0])
    near_velocity = ca.if_else(second, velocities[1], velocities[0])
    u_fallback = lpsi_control(x.pose, near, near_velocity, shape, x.gains)
    return ca.if_else(flag > 0.5, u_fallback, u)

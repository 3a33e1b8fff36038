"""One follower's whole control for one RK4 stage, symbolic: its law, switched to the obstacle
law near an obstacle, the safety guards, and saturation.

A follower is described by its :class:`Config`: the law it runs and which decisions it carries
(obstacle switching, the leader-stop hold, the l–l singular fallback). Its decisions
(:class:`~formation.control.laws.slots.Decision`) are held over a step: they are made at the
step's start (``decide``) and read unchanged at the other RK4 stages. Obstacle switching's own
decision (which obstacle, the distance held, the ramp) is made before this function runs,
among all obstacles (:func:`formation.control.laws.switching.measure` and
:func:`~.switching.decide`), so that this function sees one obstacle only: the one the
follower's mode names.

The desired shape comes with its rate (``[a, b, ȧ, ḃ]`` at the step's start); at the stage
``tau`` seconds into the step the law steers to ``[a, b] + tau [ȧ, ḃ]`` and feeds the rate
forward."""

import enum
from dataclasses import dataclass

import casadi as ca

from formation.control.laws.ll import ll_control, ll_obstacle_control
from formation.control.laws.lpsi import Frame, lpsi_control, lpsi_shape
from formation.control.laws.safety import (
    fallback_shape,
    hold_control,
    place_sine,
    singular_transition,
    stop_transition,
)
from formation.control.laws.slots import NO_COMMAND, NO_LIMIT, Decision, Obstacle, Shared
from formation.control.laws.switching import gaps, nearest_point, ramp_duration, remaining
from formation.control.laws.trail import chain_length, frame_at, frame_decision
from formation.control.model.modes import Mode
from formation.control.model.unicycle import castor


class Kind(enum.IntEnum):
    """The law a follower is given."""

    L_PSI = 0
    L_L = 1
    L_OBSTACLE = 2
    TRAIL = 3

    @property
    def mode(self) -> Mode:
        return (Mode.L_PSI, Mode.L_L, Mode.L_OBSTACLE, Mode.TRAIL)[self]

    @property
    def bearing(self) -> bool:
        """Whether the law holds a distance and a bearing to one leader (l–ψ or trail), so
        that it may switch to the obstacle law."""
        return self in (Kind.L_PSI, Kind.TRAIL)


@dataclass(frozen=True)
class Config:
    """What a follower runs: its law and its decisions (switching only for l–ψ or trail, the
    singular fallback only for l–l or a switching follower)."""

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
                    valid_switch = not switch or kind.bearing
                    valid_guard = not guard or kind == Kind.L_L or switch
                    if valid_switch and valid_guard:
                        found.append(Config(kind, switch, stop, guard))
    return tuple(found)


@dataclass(frozen=True)
class Inputs:
    """A follower's inputs: its pose (3), its leaders' poses (two of 3; the second unused
    unless l–l) and velocities (two of 2), its desired shape and rate (4), ``gains = [d, α1,
    α2]``, the obstacle its law uses (an :class:`Obstacle` row: its own for the obstacle law,
    the one its mode names when switched, zeros otherwise), the shared numbers
    (:class:`Shared`), its decisions (switching's already made this step), the step's length
    ``h`` and the stage's time ``tau`` into the step."""

    pose: ca.SX
    leaders: tuple[ca.SX, ca.SX]
    velocities: tuple[ca.SX, ca.SX]
    desired: ca.SX
    gains: ca.SX
    obstacle: ca.SX
    shared: ca.SX
    prior: ca.SX
    h: ca.SX
    tau: ca.SX

    def shape(self) -> tuple[ca.SX, ca.SX]:
        """The desired shape at this stage and its rate; desired given with its bearing's
        cosine and sine at this stage after it (the engine's stage kernels), the shape too."""
        rate = self.desired[2:4]
        shape = self.desired[0:2] + self.tau * rate
        if self.desired.numel() > 4:
            shape = ca.vertcat(shape, self.desired[4:])
        return shape, rate


@dataclass(frozen=True)
class Output:
    """The saturated ``[v, ω]``, the l–l determinant sin(γ1 − γ2) (0 without one), the
    decisions, and the :class:`Mode` code run and the obstacle index used (−1: none)."""

    velocity: ca.SX
    sin_gap: ca.SX
    decided: ca.SX
    mode: ca.SX
    obstacle: ca.SX


def follower_control(config: Config, decide: bool, x: Inputs, *, limits: bool = True) -> Output:
    """One follower's control (see the module's docstring); without ``limits``, for shared
    numbers that set none, the command unsaturated and not rate-limited (the same but for
    commands beyond ``NO_LIMIT`` or not a number)."""
    prior = [x.prior[k] for k in range(x.prior.numel())]
    decided = list(prior)
    leader, heard = x.leaders[0], x.velocities[0]
    code: ca.SX = ca.SX(float(config.kind.mode))
    used: ca.SX = ca.SX(-1.0)
    gap: ca.SX = ca.SX(0.0)
    shape, rate = x.shape()
    hold_distance: ca.SX = shape[0]
    speed = heard[0]
    frame = _frame(config, decide, x, decided)
    if config.kind.bearing:
        if config.switch:
            u, gap, hold_distance, code, used = _switched(config, decide, x, decided, frame)
        else:
            u = lpsi_control(x.pose, leader, heard, shape, x.gains, rate, frame)
    elif config.kind == Kind.L_L:
        u, gap = ll_control(
            x.pose, leader, heard, x.leaders[1], x.velocities[1], shape, x.gains, rate
        )
        if config.guard:
            u = _fallback(decide, x, u, gap, decided, x.leaders, x.velocities, shape)
        speed = ca.fmin(heard[0], x.velocities[1][0])
    else:
        u, gap = ll_obstacle_control(x.pose, leader, heard, x.obstacle, shape, x.gains, rate)
    if config.guard:
        code = ca.if_else(decided[Decision.FLAG] > 0.5, float(Mode.L_PSI), code)
    if config.stop:
        held, timer = prior[Decision.STOP], prior[Decision.TIMER]
        if decide:
            thresholds = x.shared[Shared.STOP_SPEED : Shared.DWELL + 1]
            held, timer = stop_transition(held, timer, speed, thresholds, x.h)
        decided[Decision.STOP], decided[Decision.TIMER] = held, timer
        stopped = held > 0.5
        origin = _hold_origin(config, leader, frame, decided)
        u = ca.if_else(stopped, hold_control(x.pose, origin, hold_distance, x.gains), u)
        code = ca.if_else(stopped, float(Mode.HOLD), code)
        used = ca.if_else(stopped, -1.0, used)
    v_max, w_max, v_min = x.shared[Shared.V_MAX], x.shared[Shared.W_MAX], x.shared[Shared.V_MIN]
    applied = u
    if limits:
        saturated = ca.vertcat(
            ca.fmax(v_min, ca.fmin(v_max, u[0])), ca.fmax(-w_max, ca.fmin(w_max, u[1]))
        )
        applied = _rate_limited(decide, x, saturated, prior)
    if decide:
        decided[Decision.APPLIED_V], decided[Decision.APPLIED_W] = applied[0], applied[1]
    return Output(applied, gap, ca.vertcat(*decided), code, used)


def _hold_origin(config: Config, leader: ca.SX, frame: Frame | None, decided: list[ca.SX]) -> ca.SX:
    """What the stop hold keeps its distance from: where the law measures l from (a trail
    follower's frame origin, at whose distance l its place is; the leader's axle for the other
    laws, and for the obstacle law, which holds the distance to it)."""
    if frame is None:
        return leader
    origin: ca.SX = ca.vertcat(frame.x, frame.y, frame.heading)
    if config.switch:
        origin = ca.if_else(decided[Decision.MODE] > 0, leader[:3], origin)
    return origin


def _frame(config: Config, decide: bool, x: Inputs, decided: list[ca.SX]) -> Frame | None:
    """A trail follower's frame at this stage, its decision made at the step's start
    (:func:`frame_decision`); None for the other laws, whose memory holds no frame."""
    if config.kind != Kind.TRAIL:
        return None
    leader, heard, d = x.leaders[0], x.velocities[0], x.gains[0]
    if decide:
        frame_decision(decided, leader, heard, chain_length(x.shape()[0], d), x.h)
    return frame_at(decided, leader, heard, d, x.tau)


def _rate_limited(decide: bool, x: Inputs, u: ca.SX, prior: list[ca.SX]) -> ca.SX:
    """``u`` moved from the command last applied by at most the acceleration limits times
    the time since: the step's length ``h`` when deciding (the last command was the previous
    step's), ``tau`` at the later RK4 stages (this step's). Before the first command, and for
    an absent limit, ``u`` as it is."""
    span = x.h if decide else x.tau
    last = (prior[Decision.APPLIED_V], prior[Decision.APPLIED_W])
    limits = (x.shared[Shared.A_MAX], x.shared[Shared.ALPHA_MAX])
    parts = []
    for k in range(2):
        bound = limits[k] * span
        limited = ca.fmax(last[k] - bound, ca.fmin(last[k] + bound, u[k]))
        free = limits[k] > NO_LIMIT / 2
        if decide:
            free = ca.logic_or(free, last[0] > NO_COMMAND / 2)
        parts.append(ca.if_else(free, u[k], limited))
    return ca.vertcat(*parts)


def _switched(
    config: Config,
    decide: bool,
    x: Inputs,
    decided: list[ca.SX],
    frame: Frame | None,
) -> tuple[ca.SX, ca.SX, ca.SX, ca.SX, ca.SX]:
    """A switching l–ψ (or trail, in its ``frame``) follower's control: its law in mode 0
    (its shape ramping from where a switch back left it), the obstacle law in mode > 0; its
    determinant, the leader distance a hold restores, its mode code and the obstacle index."""
    mode, held = decided[Decision.MODE], decided[Decision.HELD]
    switched = mode > 0
    leader, heard = x.leaders[0], x.velocities[0]
    since = decided[Decision.SINCE] + x.tau
    offset = ca.vertcat(decided[Decision.OFFSET_A], decided[Decision.OFFSET_B])
    shape, rate = x.shape()
    spread = ca.fmax(ca.fabs(offset[0]), shape[0] * ca.fabs(offset[1]))
    left, drift = remaining(since, ramp_duration(spread, x.shared))
    back = shape + offset * left
    u = lpsi_control(x.pose, leader, heard, back, x.gains, rate + offset * drift, frame)
    # The held clearance is the castor's; measuring the body too, it is the nearer one's.
    castor_gap, body_gap = gaps(x.pose, x.gains[0], x.obstacle, x.shared[Shared.RADIUS])
    nearer = ca.fmax(0, castor_gap - body_gap) * x.shared[Shared.BODY]
    clearance = x.shared[Shared.CLEARANCE] + nearer
    u_obstacle, obstacle_gap = ll_obstacle_control(
        x.pose, leader, heard, x.obstacle, ca.vertcat(held, clearance), x.gains
    )
    u = ca.if_else(switched, u_obstacle, u)
    gap = ca.if_else(switched, obstacle_gap, 0.0)
    if config.guard:
        q = nearest_point(castor(x.pose, x.gains[0]), x.obstacle)
        centre = ca.vertcat(q[0], q[1], 0)
        if leader.numel() == 5:  # with its heading's cosine and sine, as the leader is given
            centre = ca.vertcat(centre, 1, 0)
        wanted = ca.vertcat(held, clearance + x.obstacle[Obstacle.RADIUS])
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
    code = ca.if_else(mode > 0.5, float(Mode.L_OBSTACLE), float(config.kind.mode))
    used = ca.if_else(mode > 0.5, mode - 1, -1.0)
    return u, gap, ca.if_else(switched, held, back[0]), code, used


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

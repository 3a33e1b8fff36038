"""Leader-to-formation stability (after Tanner, Pappas & Kumar, IEEE T-RA 2004), as the
linearised response of the whole formation to a disturbance of the lead robot's turn rate.

Derivation. Both laws feed their leaders' velocities forward exactly: the l–ψ law makes
l̇ = α1 (l_d − l) and ψ̇ = α2 (ψ_d − ψ) whatever the leader does, the l–l law the same for
both distances. So a leader's disturbance does not enter its followers' shape errors at all
(their gain is zero, to the linearisation's rounding); it enters their *commands*: to hold
the shape a follower turns and speeds with its leader, and the l ω_L term of eq. (3) makes
its turn rate about l/d times its leader's. Along a chain these gains multiply, so deep
followers reach their actuator limits first, and where a command saturates the law's
guarantee, and the shape, is lost.

The analysis linearises the closed loop of every robot's pose about the formation at its
shape driving straight at ``v`` (laws translation-invariant, so the linear system is
time-invariant), with the lead robot's turn rate as the input, and evaluates the frequency
response at the disturbance's frequency: per follower the gains from the leader's turn-rate
amplitude to its own turn rate, speed and shape errors, and the disturbance amplitude at
which its commands reach ``v_max`` or ``w_max``."""

import functools
from dataclasses import dataclass
from typing import Any

import casadi as ca
import numpy as np
from numpy.typing import NDArray

from formation.control.analysis.response import (
    Loop,
    law_command,
    robot_responses,
    zero_order_hold,
)
from formation.control.events.ordering import nominal_poses
from formation.control.laws.slots import TRAIL_LINKS
from formation.control.laws.trail import chain_length, frame_continuous
from formation.control.model.formation import (
    Formation,
    LLaw,
    LObstacleLaw,
    LPsiLaw,
    TrailLaw,
)
from formation.control.model.unicycle import unicycle_rhs


@dataclass(frozen=True)
class Response:
    """Per follower (formation order): its depth in the graph (the longest path from the lead
    robot), the gains (per rad/s of the leader's turn-rate amplitude) to its turn rate
    (rad/s), speed (m/s) and shape errors (F, 2), and the leader amplitude (rad/s) at which its
    commands reach the limits (inf without limits). ``v``, ``frequency`` and the control
    ``rate`` (None: continuous time) as analysed."""

    names: tuple[str, ...]
    depth: NDArray[np.int64]
    turn_gain: NDArray[np.float64]
    speed_gain: NDArray[np.float64]
    shape_gain: NDArray[np.float64]
    saturating_amplitude: NDArray[np.float64]
    v: float
    frequency: float
    rate: float | None = None


def depths(formation: Formation) -> NDArray[np.int64]:
    level = {formation.leader: 0}
    for j in formation.order:
        f = formation.followers[j]
        level[f.name] = 1 + max(level[n] for n in f.law.leaders)
    return np.array([level[f.name] for f in formation.followers], dtype=np.int64)


def _closed_loop(formation: Formation) -> tuple[ca.Function, int]:
    """``(state, leader [v, ω]) -> (rates, commands 2R, shape values 2F)`` without
    saturation, switching or guards, and the state's size: every robot's pose (3R), then the
    links of each trail follower's frame (:data:`TRAIL_LINKS` each, formation order)."""
    robots = len(formation.names)
    trails = [j for j, f in enumerate(formation.followers) if isinstance(f.law, TrailLaw)]
    size = 3 * robots + TRAIL_LINKS * len(trails)
    x, lead = ca.SX.sym("x", size), ca.SX.sym("lead", 2)
    pose = [x[3 * i : 3 * i + 3] for i in range(robots)]
    links = {
        j: x[3 * robots + TRAIL_LINKS * k : 3 * robots + TRAIL_LINKS * (k + 1)]
        for k, j in enumerate(trails)
    }
    link_rates = {}
    velocity = {0: lead}
    shapes = [ca.SX.zeros(2)] * len(formation.followers)
    for j in formation.order:
        f, me = formation.followers[j], j + 1
        law = f.law
        leaders = [pose[formation.index(n)] for n in law.leaders]
        heard = [velocity[formation.index(n)] for n in law.leaders]
        frame = None
        if isinstance(law, TrailLaw):
            d = ca.SX(formation.d)
            length = chain_length(ca.SX(ca.DM(law.desired)), d)
            frame, link_rates[j] = frame_continuous(links[j], leaders[0], heard[0], length, d)
        u = law_command(formation, f, pose[me], leaders, heard, frame)
        velocity[me] = u
        shapes[j] = _shape(formation, law, pose, me)
    rates = ca.vertcat(
        *(unicycle_rhs(pose[i], velocity[i]) for i in range(robots)),
        *(link_rates[j] for j in trails),
    )
    commands = ca.vertcat(*(velocity[i] for i in range(robots)))
    loop = ca.Function("loop", [x, lead], [rates, commands, ca.vertcat(*shapes)])
    return loop, size


def _shape(
    formation: Formation, law: LPsiLaw | LLaw | LObstacleLaw, pose: list[ca.SX], me: int
) -> ca.SX:
    castor = pose[me][:2] + formation.d * ca.vertcat(ca.cos(pose[me][2]), ca.sin(pose[me][2]))
    leaders = [pose[formation.index(n)] for n in law.leaders]
    if isinstance(law, LPsiLaw):
        r = castor - leaders[0][:2]
        return ca.vertcat(ca.norm_2(r), ca.atan2(r[1], r[0]) - leaders[0][2])
    return ca.vertcat(*(ca.norm_2(castor - q[:2]) for q in leaders))


def _sampled(
    x0: NDArray[np.float64],
    u0: NDArray[np.float64],
    c: NDArray[np.float64],
    d: NDArray[np.float64],
    omega: float,
    period: float,
) -> NDArray[np.complex128]:
    """The state's response per unit leader ω of the loop sampled every ``period`` s: the
    plant ``ẋ = A_p x + B_p u`` (every robot a unicycle, linearised at the poses ``x0`` and
    commands ``u0``) with ``u = c x + d [v, ω_L]`` computed at each tick and held, the
    leader's command held too (as the lead robot drives it); at ``z = exp(jωT)``,
    ``x = (z − Φ − Γ c)⁻¹ Γ d_ω``."""
    robots = x0.size // 3
    x, u = ca.SX.sym("x", x0.size), ca.SX.sym("u", 2 * robots)
    pieces = [unicycle_rhs(x[3 * i : 3 * i + 3], u[2 * i : 2 * i + 2]) for i in range(robots)]
    rhs = ca.vertcat(*pieces)
    plant = ca.Function("plant", [x, u], [ca.jacobian(rhs, x), ca.jacobian(rhs, u)])
    a_p, b_p = (np.asarray(m, dtype=float) for m in plant(x0, u0))
    phi, gamma = zero_order_hold(a_p, b_p, period)
    z = np.exp(1j * omega * period)
    return np.linalg.solve(z * np.eye(len(phi)) - phi - gamma @ c, gamma @ d[:, 1])


def _with_links(formation: Formation, poses: NDArray[np.float64], size: int) -> NDArray[np.float64]:
    """The analysis' state: the poses, then each trail follower's links at its leader's
    heading (a straight run)."""
    state = np.zeros(size)
    state[: poses.size] = poses.ravel()
    k = poses.size
    for f in formation.followers:
        if isinstance(f.law, TrailLaw):
            state[k : k + TRAIL_LINKS] = poses.reshape(-1, 3)[formation.index(f.law.leader), 2]
            k += TRAIL_LINKS
    return state


def nominal(formation: Formation) -> NDArray[np.float64]:
    """Every robot's pose at its shape behind the lead robot at the origin, heading along x."""
    shapes = {f.name: np.asarray(f.law.desired, dtype=float) for f in formation.followers}
    places = nominal_poses(formation, shapes, np.zeros(3), {})
    return np.array([places[n] for n in formation.names], dtype=float)


@dataclass(frozen=True)
class _Linear:
    """The closed loop linearised about ``x0``: ``ẋ = a x + b [v, ω_L]``, commands
    ``c x + d [v, ω_L]``, shapes ``e x + f [v, ω_L]``, the commands ``u0`` there, and whether
    the state holds trail links."""

    a: NDArray[np.float64]
    b: NDArray[np.float64]
    c: NDArray[np.float64]
    d: NDArray[np.float64]
    e: NDArray[np.float64]
    f: NDArray[np.float64]
    u0: NDArray[np.float64]
    x0: NDArray[np.float64]
    links: bool


def _linearised(formation: Formation, v: float, start: NDArray[np.float64] | None) -> _Linear:
    """The loop linearised about ``start`` (by default :func:`nominal`, kept for the next
    call with the same formation and speed: ``formation analyze`` asks several times)."""
    if start is None:
        return _nominal_linearised(formation, v)
    return _linearise(formation, v, start)


@functools.lru_cache(maxsize=2)
def _nominal_linearised(formation: Formation, v: float) -> _Linear:
    return _linearise(formation, v, None)


def _linearise(formation: Formation, v: float, start: NDArray[np.float64] | None) -> _Linear:
    loop, size = _closed_loop(formation)
    poses = nominal(formation) if start is None else np.asarray(start, dtype=float)
    x0 = _with_links(formation, poses, size)
    x, lead = ca.SX.sym("x", x0.size), ca.SX.sym("lead", 2)
    rates, commands, shapes = loop(x, lead)
    jac = ca.Function(
        "linearised",
        [x, lead],
        [ca.jacobian(o, v_) for o in (rates, commands, shapes) for v_ in (x, lead)],
    )
    a, b, c, d, e, f = (np.asarray(m, dtype=float) for m in jac(x0, [v, 0.0]))
    if start is None:  # a straight run: evaluated, a deep chain's rounding grows l/d a link
        u0 = np.tile([v, 0.0], len(formation.names))
    else:
        u0 = np.asarray(loop(x0, [v, 0.0])[1], dtype=float).ravel()
    return _Linear(a, b, c, d, e, f, u0, x0, size > poses.size)


def frequency_response(
    formation: Formation,
    v: float,
    frequency: float,
    start: NDArray[np.float64] | None = None,
    *,
    rate: float | None = None,
) -> Response:
    """The formation's response to the lead robot's turn rate disturbed at ``frequency`` (Hz)
    while it drives straight at ``v`` (m/s), about the poses ``start`` (by default
    :func:`nominal`); with a control ``rate`` (Hz), of the loop as it runs: every robot's
    command computed at each tick and held until the next (see :func:`_sampled`)."""
    lin = _linearised(formation, v, start)
    if rate is not None and lin.links:
        raise ValueError("the sampled analysis takes no trail followers (their links are states)")
    if start is None and not lin.links:
        loop = Loop(None if rate is None else 1.0 / rate)
        states, commands = robot_responses(formation, v, np.array([frequency]), loop, lin.x0)
        shapes = (lin.e @ states[0].ravel()).reshape(-1, 2)
        return response_of(
            formation, commands[0, 1:], shapes, lin.u0, v=v, frequency=frequency, rate=rate
        )
    a, b, c, d, e, f, u0 = lin.a, lin.b, lin.c, lin.d, lin.e, lin.f, lin.u0
    omega = 2 * np.pi * frequency
    state: NDArray[np.complex128]
    if rate is None:
        # per unit leader ω
        state = np.asarray(np.linalg.solve(1j * omega * np.eye(len(a)) - a, b[:, 1]), complex)
    else:
        state = _sampled(lin.x0, u0, c, d, omega, 1.0 / rate)
    command = (c @ state + d[:, 1]).reshape(-1, 2)[1:]
    shape = (e @ state + f[:, 1]).reshape(-1, 2)
    return response_of(formation, command, shape, u0, v=v, frequency=frequency, rate=rate)


def response_of(
    formation: Formation,
    command: NDArray[Any],
    shape: NDArray[Any],
    u0: NDArray[np.float64],
    *,
    v: float,
    frequency: float,
    rate: float | None,
) -> Response:
    """The :class:`Response` of the followers' commands ``(F, 2)`` and shapes ``(F, 2)`` per
    unit leader ω (complex amplitudes), about the nominal commands ``u0`` (2R)."""
    turn, speed = np.abs(command[:, 1]), np.abs(command[:, 0])
    nominal_u = u0.reshape(-1, 2)[1:]
    return Response(
        names=tuple(f.name for f in formation.followers),
        depth=depths(formation),
        turn_gain=turn,
        speed_gain=speed,
        shape_gain=np.abs(shape),
        saturating_amplitude=saturating_amplitudes(formation, turn, speed, nominal_u),
        v=v,
        frequency=frequency,
        rate=rate,
    )


def saturating_amplitudes(
    formation: Formation,
    turn: NDArray[np.float64],
    speed: NDArray[np.float64],
    nominal_u: NDArray[np.float64],
) -> NDArray[np.float64]:
    """Per follower, the leader amplitude (rad/s) at which its command, ``nominal_u`` plus
    ``turn`` and ``speed`` per rad/s, first reaches ``w_max`` or ``v_max`` (inf without; 0
    where the nominal command is at the limit already, or a gain overflowed)."""
    limits = []
    for j in range(len(turn)):
        room = []
        if formation.w_max is not None and turn[j] > 0:
            room.append((formation.w_max - abs(nominal_u[j, 1])) / turn[j])
        if formation.v_max is not None and speed[j] > 0:
            room.append((formation.v_max - abs(nominal_u[j, 0])) / speed[j])
        limits.append(max(0.0, min(room)) if room else np.inf)
    return np.array(limits)

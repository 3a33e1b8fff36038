"""The trail law: a follower drives where its leader drove, l behind it along its path.

Behind a turning leader the l–ψ place swings sideways by l δθ_L at once, so a follower's turn
rate is up to l/d times its leader's (|G(jω)|² = (v² + l²ω²)/(v² + d²ω²), with a
right-half-plane zero at v/l) and a file amplifies down its length. Followers in file should
drive where the leader drove: the point behind it along its own path (path following by arc
length, Bom, Thuilot, Marmoiton & Martinet, ICRA 2005; string stability as in the platoons of
Swaroop & Hedrick, IEEE TAC 1996). That point needs the leader's past path; this law needs
:data:`~formation.control.laws.slots.TRAIL_LINKS` numbers per follower instead.

The frame. A chain of N links, each of length λ = L/N, follows the leader's heading by arc
length s, each link a first-order lag of the one before::

    dz_1/ds = (θ_L − z_1)/λ,   dz_k/ds = (z_{k−1} − z_k)/λ,   φ = (z_1 + … + z_N)/N

with ``L = |l u(ψ) − d e_1|`` the castor-to-castor distance the shape asks for (l + d in
file). The place is ``p_L + d (u(z_N) − u(φ)) + l u(φ + ψ)``: l–ψ's place measured from the
origin ``o = p_L + d (u(z_N) − u(φ))`` at the heading φ. On a straight run it is l–ψ's.

Why it is string-stable. Linearised about a straight run at v, write ``q = 1/(1 + λ p)``
(p = d/ds), so ``z_k = q^k θ_L``. The identity ``1 − q^N = λ p (q + q² + … + q^N)`` gives
``y_L − L φ = q^N y_L``, and in file (ψ = π) the place's offset across the path is
``y_L − L φ + d z_N = q^N (y_L + d θ_L)``: the leader's castor path passed through N lags of
length λ, a positive kernel whose mean is the arc-length delay L. A follower whose castor
holds it turns at (docs/stability.md)::

    ω_F / ω_L = (1 + s L/(N v))^(−N),   |·| ≤ 1 at every frequency

with a positive impulse response, so in the linear range no robot's peak turn rate is above
its leader's, and no right-half-plane zero. The kernel's variance L²/N is the price: on an
arc of radius R the place runs inside the path by about L²/(2 N R). The origin is built from
the leader's axle and the smooth z_N, not from its castor, whose path has a corner wherever
ω_L jumps; a castor origin turned the first follower 1.18× faster than its leader at such a
corner (a 1 m arc at 0.5 m/s).

The law is l–ψ's (:func:`~formation.control.laws.lpsi.lpsi_control`) in the frame, so its
shape errors there decay as exp(−α t) exactly as l–ψ's do.

In steps. The links are decisions, updated at each step's start by the exact solution of each
lag for its input held at the mean of its values at the step's start and end
(``z_k += (1 − exp(−N |v_L| h / L)) (mean z_{k−1} − z_k)``: stable at any step, and lagging
as the continuous chain does to first order in h); φ and z_N move linearly over the step, and
the law is fed those same rates."""

import casadi as ca

from formation.control.laws.lpsi import Frame, lpsi_shape
from formation.control.laws.slots import TRAIL_LINKS, Decision
from formation.control.model.unicycle import wrap_angle


def chain_length(desired: ca.SX, d: ca.SX) -> ca.SX:
    """``L = |l u(ψ) − d e_1|``: the castor-to-castor distance of ``desired = [l, ψ]``."""
    return ca.sqrt(
        (desired[0] * ca.cos(desired[1]) - d) ** 2 + (desired[0] * ca.sin(desired[1])) ** 2
    )


def _mean(links: list[ca.SX]) -> ca.SX:
    total = links[0]
    for z in links[1:]:
        total = total + z
    return total / len(links)


def _origin(leader: ca.SX, tail: ca.SX, heading: ca.SX, d: ca.SX) -> tuple[ca.SX, ca.SX]:
    return (
        leader[0] + d * (ca.cos(tail) - ca.cos(heading)),
        leader[1] + d * (ca.sin(tail) - ca.sin(heading)),
    )


def _frame(
    leader: ca.SX,
    velocity: ca.SX,
    d: ca.SX,
    heading: ca.SX,
    turn: ca.SX,
    tail: ca.SX,
    tail_turn: ca.SX,
) -> Frame:
    x, y = _origin(leader, tail, heading, d)
    # The origin's velocity, world frame: the leader's, and d (ż_N n(z_N) − φ̇ n(φ)).
    vx = velocity[0] * ca.cos(leader[2]) - d * (tail_turn * ca.sin(tail) - turn * ca.sin(heading))
    vy = velocity[0] * ca.sin(leader[2]) + d * (tail_turn * ca.cos(tail) - turn * ca.cos(heading))
    c, s = ca.cos(heading), ca.sin(heading)
    return Frame(x, y, heading, vx * c + vy * s, vy * c - vx * s, turn)


def frame_decision(
    decided: list[ca.SX], leader: ca.SX, velocity: ca.SX, length: ca.SX, h: ca.SX
) -> None:
    """Move the frame over the step of length ``h`` that starts now, in ``decided`` (its
    :class:`Decision` slots): the links towards the leader's heading, and the frame's and the
    last link's headings at the step's start with their rates over it. ``length`` is the
    chain's length L."""
    started = decided[Decision.FRAME_SET] > 0.5
    links = [
        ca.if_else(started, decided[Decision.LINKS + k], leader[2]) for k in range(TRAIL_LINKS)
    ]
    reach = TRAIL_LINKS * ca.fabs(velocity[0]) / length
    share = -ca.expm1(-reach * h)
    target = links[0] + wrap_angle(leader[2] - links[0])  # θ_L, unwrapped to the first link
    before, after = target, target + h * velocity[1]
    moved = []
    for z in links:
        z_new = z + share * ((before + after) / 2 - z)
        before, after = z, z_new
        moved.append(z_new)
    start, end = _mean(links), _mean(moved)
    lag = target - links[-1]
    stepped = h > 0
    span = ca.fmax(h, 1e-300)
    decided[Decision.FRAME] = start
    decided[Decision.FRAME_RATE] = ca.if_else(
        stepped, (end - start) / span, reach * lag / TRAIL_LINKS
    )
    decided[Decision.TAIL] = links[-1]
    tail_rate = reach * (links[-2] - links[-1])
    decided[Decision.TAIL_RATE] = ca.if_else(stepped, (moved[-1] - links[-1]) / span, tail_rate)
    decided[Decision.FRAME_SET] = ca.SX(1.0)
    for k, z in enumerate(moved):
        decided[Decision.LINKS + k] = z


def frame_at(decided: list[ca.SX], leader: ca.SX, velocity: ca.SX, d: ca.SX, tau: ca.SX) -> Frame:
    """The frame ``tau`` seconds into the step, its headings moved on linearly."""
    turn, tail_turn = decided[Decision.FRAME_RATE], decided[Decision.TAIL_RATE]
    heading = decided[Decision.FRAME] + tau * turn
    tail = decided[Decision.TAIL] + tau * tail_turn
    return _frame(leader, velocity, d, heading, turn, tail, tail_turn)


def measured_shape(
    follower: ca.SX, leader: ca.SX, prior: list[ca.SX] | ca.SX, d: ca.SX
) -> tuple[ca.SX, ca.SX]:
    """``(l, ψ)`` of a follower as a trail law measures them, in the frame at the step's
    start; where the frame is unset (the other laws) that is the plain l–ψ measure."""
    links = [prior[Decision.LINKS + k] for k in range(TRAIL_LINKS)]
    heading, tail = _mean(links), links[-1]
    x, y = _origin(leader, tail, heading, d)
    rx = follower[0] + d * ca.cos(follower[2]) - x
    ry = follower[1] + d * ca.sin(follower[2]) - y
    c, s = ca.cos(heading), ca.sin(heading)
    along, across = rx * c + ry * s, ry * c - rx * s
    l_plain, psi_plain, _ = lpsi_shape(follower, leader, d)
    framed = prior[Decision.FRAME_SET] > 0.5
    l_framed, psi_framed = ca.sqrt(along**2 + across**2), ca.atan2(across, along)
    return ca.if_else(framed, l_framed, l_plain), ca.if_else(framed, psi_framed, psi_plain)


def frame_continuous(
    links: ca.SX, leader: ca.SX, velocity: ca.SX, length: ca.SX, d: ca.SX
) -> tuple[Frame, ca.SX]:
    """The frame of the continuous-time law, its ``links`` a state of their own (for the
    linear analysis, :mod:`formation.control.analysis.stability`): the frame and the links'
    rates."""
    reach = TRAIL_LINKS * ca.fabs(velocity[0]) / length
    ahead = [leader[2]] + [links[k] for k in range(TRAIL_LINKS - 1)]
    rates = [reach * (ahead[k] - links[k]) for k in range(TRAIL_LINKS)]
    heading = _mean([links[k] for k in range(TRAIL_LINKS)])
    frame = _frame(leader, velocity, d, heading, _mean(rates), links[TRAIL_LINKS - 1], rates[-1])
    return frame, ca.vertcat(*rates)

"""The safety filter: a robot's command changed as little as possible so that it keeps apart
from every robot, disc and wall it senses, by control barrier functions on its castor point
(Wang, Ames & Egerstedt, IEEE T-RO 2017).

The castor point ``p = (x + e cos θ, y + e sin θ)`` (``e`` the filter's projection distance)
moves at ``u = ṗ = J(θ) [v, ω]``, ``J`` invertible for ``e > 0``. Each sensed object gives
one barrier ``h = |p − q| − D`` (``q`` the other castor, or the obstacle's point nearest
``p``; ``D`` what keeps the bodies apart: each body lies within ``radius + e`` of its castor)
and one linear constraint ``n · (u − w) ≥ −κ(h)``, ``n`` the unit normal from ``q`` to
``p`` and ``w`` the other's measured velocity. The robot takes the whole responsibility:
both robots of a pair filter, and each assumes the other keeps its last command.

``κ(h) = min(γ h, sqrt(b h))`` for ``h ≥ 0`` (``γ h`` below): its square-root part is the
braking curve, along which the closing speed falls at ``b / 2``, and on its linear part at
most at ``γ² h ≤ b``; ``b`` is half the acceleration limit, so the closing speed the
constraint allows is one the robot can brake from before ``h`` reaches 0. κ is continuous
in the state, so the filtered command is too: no chattering.

The QP ``min (v − v_nom)² + (c (ω − ω_nom))²`` (``c`` the turn weight: the castor's own
metric, ``c = e``, lets a QP turn the robot away where braking is what keeps it safe) over
the constraints and the box of commands the limits and the
acceleration limits leave (``v`` and ``ω`` within both, as half-planes in ``u``; each side
they leave open closed at the nominal ± twice the sum of the distances by which it misses
each constraint, :mod:`.filter_command`: unbounded, the QP took far-off commands) has a
2-D decision: it is solved exactly by enumerating its candidates (the nominal, the
projection onto each constraint's line, the intersection of each pair of lines) and keeping
the feasible one of least cost (:func:`~.enumeration.least_cost`). The nominal command is
first moved from the last applied one within the acceleration limits (a follower's kernel
has done so already: its command comes through unchanged; the lead robot's plan does not know
what the filter did). Where it then meets every barrier constraint it is returned as it is,
bit for bit: the compiled controller tests this first, by a kernel of its own, and solves the
program only where it fails (:mod:`.filter_command`).

A moving disc. Coming at ``p`` at ``s = max(n · w, 0)``, it is kept clear only if the robot's
castor moves away along ``n`` at ``s`` by the time ``h`` reaches 0; braking is not enough. A
robot whose heading (or, where it may reverse at ``s``, its heading's opposite) is at ``φ`` to
``n`` has to turn by ``φ`` first, at least ``T(φ) = 2 sqrt(φ / α)`` (``φ ≤ ω_max² / α``) or
``φ / ω_max + ω_max / α`` (``α`` the turn-rate acceleration limit), and then to speed up to
``s`` at ``a_max``: the disc comes ``L = s T(φ) + s² / (2 a_max)`` nearer meanwhile
(:func:`escape_lead`). Its constraint is therefore ``n · (u − w) ≥ −κ(h − L)``: the robot is
to be moving away at the disc's speed when the disc is ``L`` from contact, and the last ``L``
is the room it needs to get there. ``L`` is 0, bit for bit, for an obstacle that does not
come at the robot, and a robot's neighbour (whose own filter takes its share) keeps
``κ(h)``.

No feasible command. A robot that has to turn before it can get away (``h − L < 0``), or
constraints from several sides, may leave no command in the box that meets them all. Where the
limits bound the box the filter then takes its command of greatest least slack ``max_z min_i
(a_i · z − b_i)`` (m/s of castor velocity; :func:`~.enumeration.most_slack`: a linear program
in ``(z, t)`` whose optimum is a vertex where three of its constraints are active, all
enumerated): the command that brings the worst-kept constraint back fastest, against one disc a
turn towards ``n`` and a speed-up along it at the limits, the escape ``L`` was measured for. It
is the QP's command where the feasible set shrinks to a point (both are the point of zero least
slack), so the filter's command does not jump as the constraints become infeasible. Braking to
rest instead (the box's command nearest ``[0, 0]``, as the filter did) left a robot at rest
with a disc at it a box of ``±a_max`` per tick that held no safe command tick after tick: it
stood until the disc walked into it. Where the limits leave the box open (its own bound
closes it for the QP alone) the filter still brakes.

What it guarantees: a disc slower than the robot (``s ≤ v_max``) walking straight at it
from any side, at rest or driving, never touches it (``tests/test_barrier.py``). What it
gives up: a disc faster than the robot can go cannot be evaded (no command separates); ``L``
assumes the turn starts from rest (a robot turning the other way needs ``|ω| / α`` more), a
disc that turns towards the robot is seen a tick late, and discs closing in from opposite
sides may leave no way out; and a moving disc is given a wider berth, ``L`` up to
``s (π / (2 ω_max) + ω_max / α) + s² / (2 a_max)`` (0.45 m for 0.4 m/s, ``ω_max = 2``,
``α = 8``, ``a_max = 2``)."""

import enum
from dataclasses import dataclass

import casadi as ca

from formation.control.laws.slots import NO_COMMAND, NO_LIMIT, OBSTACLE, Obstacle, Shared
from formation.control.laws.switching import nearest_point
from formation.control.model.validation import check, non_negative, positive

NEIGHBOURS = 4
"""Robot rows a filter senses: the nearest other robots within range."""
OBSTACLES = 3
"""Obstacle rows a filter senses: the nearest obstacles (by the castor's clearance)."""


class Neighbour(enum.IntEnum):
    """A sensed robot's row: its pose, the command it last applied (``NO_COMMAND``: none
    yet, taken as standing still) and whether the row is used (1) or padding (0)."""

    X = 0
    Y = 1
    THETA = 2
    V = 3
    W = 4
    USED = 5


NEIGHBOUR = len(Neighbour)


class FilterParam(enum.IntEnum):
    """The filter's numbers: on (1) or off (0), the margin (m) beyond the bodies' contact, the
    class-K gain γ (1/s), the castor projection distance (m), the sensing range (m) and the
    weight (m) of a turn rate against a speed in the QP's cost (1 rad/s costs what
    ``TURN`` m/s does)."""

    ENABLED = 0
    MARGIN = 1
    GAIN = 2
    PROJECTION = 3
    RANGE = 4
    TURN = 5


FILTER_PARAMS = len(FilterParam)


@dataclass(frozen=True, kw_only=True)
class SafetyFilter:
    """The safety filter's settings: ``enabled``, the ``margin`` (m) kept beyond the bodies'
    contact, the class-K ``gain`` γ (1/s), the castor ``projection`` distance (m), the
    sensing ``range`` (m; None: everything) and the ``turn`` weight (m)."""

    enabled: bool = True
    margin: float = 0.05
    gain: float = 4.0
    projection: float = 0.05
    range: float | None = None
    turn: float = 0.3

    def __post_init__(self) -> None:
        non_negative(self.margin, "margin")
        positive(self.gain, "gain")
        positive(self.projection, "projection")
        positive(self.turn, "turn")
        if self.range is not None:
            positive(self.range, "range")
        check(isinstance(self.enabled, bool), "enabled", "must be true or false")

    def values(self) -> list[float]:
        """The :class:`FilterParam` numbers."""
        values = [0.0] * FILTER_PARAMS
        values[FilterParam.ENABLED] = float(self.enabled)
        values[FilterParam.MARGIN], values[FilterParam.GAIN] = self.margin, self.gain
        values[FilterParam.PROJECTION], values[FilterParam.TURN] = self.projection, self.turn
        values[FilterParam.RANGE] = NO_LIMIT if self.range is None else self.range
        return values


class Status(enum.IntEnum):
    """What the filter did to a command: kept it, changed it to the QP's command, or found no
    command meeting every constraint and took the one that best meets them (``BRAKING``: the name
    from when it braked to rest there)."""

    NOMINAL = 0
    CHANGED = 1
    BRAKING = 2


@dataclass(frozen=True)
class Sensed:
    """What a filter senses: ``neighbours`` (NEIGHBOURS rows of :class:`Neighbour`),
    ``obstacles`` and ``before`` (OBSTACLES rows, now and ``span`` s earlier: their velocity
    is the difference over ``span``, 0 for ``span`` = 0) and which obstacle rows are
    ``used``."""

    neighbours: ca.SX
    obstacles: ca.SX
    before: ca.SX
    used: ca.SX
    span: ca.SX


@dataclass(frozen=True)
class Headings:
    """The cos and sin of the robot's heading (``own``, 2) and of each neighbour row's
    (``neighbours``, 2 per row; a padding row's heading 0 gives [1, 0]): inputs, as the
    driver computes each robot's once a stage."""

    own: ca.SX
    neighbours: ca.SX


def kappa(h: ca.SX, gain: ca.SX, brake: ca.SX) -> ca.SX:
    """The closing speed a barrier value ``h`` allows (negative: the speed of separation it
    asks for)."""
    return ca.if_else(h >= 0, ca.fmin(gain * h, ca.sqrt(brake * ca.fmax(h, 0))), gain * h)


COINCIDENT = 1e-9
"""m: castor points closer than this have no normal between them, and their row is left out:
the robots' laws, not the filter, part them (a normal rounded down towards 0 made the QP
divide by nearly 0: 8.7 m/s at 1e-13 m apart, 2,700 m/s where two robots started at one
point; a normal of the robot's own heading drove two robots of one pose backwards together)."""


def _half_plane(p: ca.SX, q: ca.SX, w: ca.SX, reach: ca.SX) -> tuple[ca.SX, ca.SX, ca.SX, ca.SX]:
    """``(a, a · w, h, apart)``: the unit normal from ``q`` to ``p``, the speed at which
    ``q``, moving at ``w``, comes at ``p`` along it, the barrier ``|p − q| − reach``, and
    whether the points are apart enough to have a normal (:data:`COINCIDENT`)."""
    dx, dy = p[0] - q[0], p[1] - q[1]
    distance = ca.sqrt(dx * dx + dy * dy)
    scale = ca.fmax(distance, COINCIDENT)
    a = ca.vertcat(dx / scale, dy / scale)
    return a, a[0] * w[0] + a[1] * w[1], distance - reach, distance > COINCIDENT


def turn_time(angle: ca.SX, shared: ca.SX) -> ca.SX:
    """The least time (s) a robot at rest in its turn takes to turn by ``angle`` (rad, ≥ 0)
    within ``w_max`` and ``alpha_max``."""
    rate, accel = shared[Shared.W_MAX], shared[Shared.ALPHA_MAX]
    short = angle * accel <= rate * rate
    return ca.if_else(short, 2 * ca.sqrt(angle / accel), angle / rate + rate / accel)


def escape_lead(heading: ca.SX, a: ca.SX, approach: ca.SX, shared: ca.SX) -> ca.SX:
    """How much nearer (m) an object coming at the robot at ``approach`` m/s along ``a`` (the
    unit normal towards the robot; ``heading`` the cos and sin of the robot's) comes while
    the robot gets away from it: its
    ``approach`` over the time the robot takes to turn its heading (or, where it may reverse
    as fast, the heading's opposite) onto ``a``, and the distance it gains while it then
    speeds up to ``approach`` at ``a_max``. 0 for an object that does not come at it."""
    s = ca.fmax(approach, 0)
    along = a[0] * heading[0] + a[1] * heading[1]
    reverses = -shared[Shared.V_MIN] >= s
    cosine = ca.fmin(1, ca.if_else(reverses, ca.fabs(along), along))
    angle = ca.acos(ca.fmax(-1, cosine))
    return s * turn_time(angle, shared) + s * s / (2 * shared[Shared.A_MAX])


def _castor_velocity(heading: ca.SX, command: ca.SX, e: ca.SX) -> ca.SX:
    c, s = heading[0], heading[1]
    return ca.vertcat(command[0] * c - e * command[1] * s, command[0] * s + e * command[1] * c)


def barrier_rows(
    pose: ca.SX,
    sensed: Sensed,
    shared: ca.SX,
    params: ca.SX,
    headings: Headings,
    *,
    obstacles: bool = True,
    neighbours: int = NEIGHBOURS,
) -> list[tuple[ca.SX, ca.SX, ca.SX]]:
    """Every sensed object's constraint ``(a, b, used)`` on the castor velocity; without
    ``obstacles`` the first ``neighbours`` rows' alone (what the rest are where only those
    rows are used)."""
    robots, now_rows, before = sensed.neighbours, sensed.obstacles, sensed.before
    used, span = sensed.used, sensed.span
    e, radius = params[FilterParam.PROJECTION], shared[Shared.RADIUS]
    gain, margin = params[FilterParam.GAIN], params[FilterParam.MARGIN]
    brake = shared[Shared.A_MAX] / 2
    p = _castor_point(pose, headings.own, e)
    rows = []
    for k in range(NEIGHBOURS if obstacles else neighbours):
        row = robots[NEIGHBOUR * k : NEIGHBOUR * (k + 1)]
        heading = headings.neighbours[2 * k : 2 * k + 2]
        other = _castor_point(row, heading, e)
        command = ca.if_else(row[Neighbour.V] > NO_COMMAND / 2, ca.SX.zeros(2), row[3:5])
        w = _castor_velocity(heading, command, e)
        a, approach, h, apart = _half_plane(p, other, w, 2 * (radius + e) + margin)
        used_row = ca.logic_and(row[Neighbour.USED] > 0.5, apart)
        rows.append((a, approach - kappa(h, gain, brake), used_row))
    for k in range(OBSTACLES if obstacles else 0):
        now = now_rows[OBSTACLE * k : OBSTACLE * (k + 1)]
        then = before[OBSTACLE * k : OBSTACLE * (k + 1)]
        moved = ca.vertcat(now[0] - then[0], now[1] - then[1])
        w = ca.if_else(span > 0, moved / ca.fmax(span, 1e-300), ca.SX.zeros(2))
        q = nearest_point(p, now)
        reach = radius + e + margin + now[Obstacle.RADIUS]
        a, approach, h, apart = _half_plane(p, q, w, reach)
        lead = escape_lead(headings.own, a, approach, shared)
        rows.append(
            (a, approach - kappa(h - lead, gain, brake), ca.logic_and(used[k] > 0.5, apart))
        )
    return rows


def heading_of(pose: ca.SX) -> ca.SX:
    """The cos and sin of a pose's heading."""
    return ca.vertcat(ca.cos(pose[2]), ca.sin(pose[2]))


def _castor_point(pose: ca.SX, heading: ca.SX, e: ca.SX) -> ca.SX:
    return ca.vertcat(pose[0] + e * heading[0], pose[1] + e * heading[1])


def clearance(pose: ca.SX, obstacle: ca.SX, params: ca.SX) -> ca.SX:
    """The distance of a robot's castor point (the filter's) from an obstacle's surface: what
    picks the obstacles a filter senses."""
    p = _castor_point(pose, heading_of(pose), params[FilterParam.PROJECTION])
    q = nearest_point(p, obstacle)
    dx, dy = p[0] - q[0], p[1] - q[1]
    return ca.sqrt(dx * dx + dy * dy) - obstacle[Obstacle.RADIUS]


def held_off(barrier: SafetyFilter, *, radius: float, d: float, body: bool) -> float:
    """The largest switching measure (m) at which ``barrier`` can hold a follower still against
    a flat obstacle (its point at the barrier, ``h = 0``), over its headings: the castor's
    clearance ``radius + e + margin − (d − e) cos φ`` (φ the heading's angle to the inward
    normal), with ``body`` the smaller of that and the body's ``e + margin + e cos φ``.
    Switching entered below it may never engage where the filter holds the follower off
    (docs/safety.md)."""
    e, margin = barrier.projection, barrier.margin
    point = radius + e + margin

    def measured(c: float) -> float:
        castor = point - (d - e) * c
        return min(castor, e + margin + e * c) if body else castor

    crossing = min(1.0, radius / d) if d > 0 else 1.0
    return max(measured(c) for c in (0.0, 1.0, crossing))

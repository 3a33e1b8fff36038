"""Obstacle switching (the paper's Sec. 3): an l–ψ follower that comes near an obstacle switches
to l–l on its leader and the obstacle, and back once its place in the formation is clear.

Obstacles are discs and walls (rectangles), both rounded rectangles to the laws (a disc has no
length, a wall no rounding); an obstacle law steers by the obstacle's point nearest the castor,
a stationary "leader" whose distance has the surface's normal as its gradient.

Both thresholds apply to one measure: ``m``, the smaller of the clearances from an obstacle's
surface of the follower's castor and of the place its l–ψ shape asks for. A follower in l–ψ
switches when ``m < distance`` for some obstacle (the nearest): it then holds its current
distance to its leader and a clearance ``clearance`` of its castor (with ``body``, of
whichever of its castor and its body is nearer the obstacle).
It switches back when ``m > distance + hysteresis`` for that obstacle, which needs the held
clearance above that exit threshold (by default ``distance + 1.5 hysteresis``). After a switch
back, switching again needs ``m`` to fall by a whole ``hysteresis``: no chattering.

After a switch back its l–ψ shape ramps from the one it has to the desired one along the
smooth step 3s² − 2s³ with its rate fed forward, over ``1.5 offset / ramp_rate`` (at least
``ramp_min``), instead of jumping. Modes change at the start of a step and hold during it.

With ``body`` the measure includes the clearance of the robot's body (a disc of the robots'
radius round its axle centre), not only its castor's: it switches sooner where the body is
nearer the obstacle than the castor (tested on such a case). Off by default: measured on the
built-ins, it turned the reversing of ``obstacle_optimal``'s R4 from −0.87 m/s to −0.06 m/s
but made ``obstacle_line``'s R4 reverse at −1.19 m/s (0 without), because the earlier switch
ties it to a leader that is itself going round the obstacle."""

from dataclasses import dataclass

import casadi as ca

from formation.control.laws.slots import SWITCH_MEMORY, Decision, Obstacle, Shared
from formation.control.laws.trail import measured_shape
from formation.control.model.unicycle import castor, wrap_angle
from formation.control.model.validation import check, positive


@dataclass(frozen=True)
class Switching:
    """Thresholds (m) of obstacle switching; ``clearance`` defaults to
    ``distance + 1.5 hysteresis``; the ramp after a switch back peaks at ``ramp_rate`` (m/s)
    and takes at least ``ramp_min`` (s); ``body`` measures the robot's body too."""

    distance: float
    hysteresis: float = 0.2
    clearance: float | None = None
    ramp_rate: float = 0.5
    ramp_min: float = 0.5
    body: bool = False

    def __post_init__(self) -> None:
        positive(self.distance, "distance")
        positive(self.hysteresis, "hysteresis")
        positive(self.ramp_rate, "ramp_rate")
        positive(self.ramp_min, "ramp_min")
        if self.clearance is not None:
            positive(self.clearance, "clearance")
        check(
            self.held_clearance > self.exit_distance,
            "clearance",
            f"must exceed distance + hysteresis = {self.exit_distance:g} "
            f"(got {self.held_clearance:g})",
        )

    @property
    def exit_distance(self) -> float:
        return self.distance + self.hysteresis

    @property
    def held_clearance(self) -> float:
        if self.clearance is None:
            return self.distance + 1.5 * self.hysteresis
        return self.clearance


def nearest_point(point: ca.SX, obstacle: ca.SX) -> ca.SX:
    """The point of an obstacle's core rectangle (:class:`Obstacle` row) nearest ``point``
    (2): itself inside, a disc's centre for a disc."""
    c, s = ca.cos(obstacle[Obstacle.ANGLE]), ca.sin(obstacle[Obstacle.ANGLE])
    dx, dy = point[0] - obstacle[Obstacle.X], point[1] - obstacle[Obstacle.Y]
    half_x, half_y = obstacle[Obstacle.HALF_LENGTH], obstacle[Obstacle.HALF_WIDTH]
    qx = ca.fmax(-half_x, ca.fmin(half_x, c * dx + s * dy))
    qy = ca.fmax(-half_y, ca.fmin(half_y, -s * dx + c * dy))
    return ca.vertcat(
        obstacle[Obstacle.X] + (c * qx - s * qy), obstacle[Obstacle.Y] + (s * qx + c * qy)
    )


def surface_distance(point: ca.SX, obstacle: ca.SX) -> ca.SX:
    """Distance from ``point`` (2) to an obstacle's surface (:class:`Obstacle` row); for a
    disc ``|point − centre| − radius``."""
    q = nearest_point(point, obstacle)
    return ca.sqrt((point[0] - q[0]) ** 2 + (point[1] - q[1]) ** 2) - obstacle[Obstacle.RADIUS]


def gaps(follower: ca.SX, d: ca.SX, obstacle: ca.SX, radius: ca.SX) -> tuple[ca.SX, ca.SX]:
    """The clearances of the follower's castor (a point) and of its body (a disc of
    ``radius`` round its axle centre) from an obstacle's surface."""
    return (
        surface_distance(castor(follower, d), obstacle),
        surface_distance(follower[:2], obstacle) - radius,
    )


def measure(
    follower: ca.SX,
    leader: ca.SX,
    desired: ca.SX,
    d: ca.SX,
    obstacle: ca.SX,
    radius: ca.SX,
    body: ca.SX,
) -> ca.SX:
    """Switching's measure ``m`` for one obstacle: the smaller of the clearances of the
    follower's castor and of the place its l–ψ shape asks for, and with ``body`` > 0 of its
    body (a disc of ``radius`` round its axle centre) too."""
    bearing = leader[2] + desired[1]
    spot = ca.vertcat(
        leader[0] + desired[0] * ca.cos(bearing), leader[1] + desired[0] * ca.sin(bearing)
    )
    castor_gap, body_gap = gaps(follower, d, obstacle, radius)
    nearer = ca.fmin(castor_gap, surface_distance(spot, obstacle))
    return ca.if_else(body > 0, ca.fmin(nearer, body_gap), nearer)


def ramp_duration(offset: ca.SX, shared: ca.SX) -> ca.SX:
    """How long a switch's ramp takes to take ``offset`` (m) away: the smooth step's peak rate,
    1.5 offset / duration, at most the ramp rate, and at least the shortest ramp."""
    rate = shared[Shared.RAMP_RATE]
    return ca.fmax(shared[Shared.RAMP_MIN], 1.5 * ca.fabs(offset) / rate)


def remaining(since: ca.SX, duration: ca.SX) -> tuple[ca.SX, ca.SX]:
    """The part of a ramp's offset left ``since`` s after it began, ``1 − (3x² − 2x³)`` with
    ``x = since / duration`` (0 after it), and its time derivative."""
    x = ca.fmin(since / duration, 1.0)
    return 1 - x**2 * (3 - 2 * x), -6 * x * (1 - x) / duration


def decide(
    prior: ca.SX,
    current: ca.SX,
    nearest: ca.SX,
    follower: ca.SX,
    leader: ca.SX,
    desired: ca.SX,
    d: ca.SX,
    shared: ca.SX,
    h: ca.SX,
    frame: ca.SX,
) -> ca.SX:
    """A switching follower's decisions (:class:`Decision`, the ``SWITCH_MEMORY`` slots of
    ``prior``) after one step's decision, ``frame`` its trail frame (``Block.FRAME``'s slots;
    zeros, unset, for the other laws); ``current`` is the measure of the obstacle of its mode
    (anything in mode 0), ``nearest`` the obstacle (j + 1) of the smallest measure below the
    entry distance (0: none), ``desired`` its l–ψ shape now, ``h`` the last step.

    On entry it holds its present distance to its leader; on exit its l–ψ shape ramps from
    the one it has to the desired one (the offsets and the time since)."""
    mode, held = prior[Decision.MODE], prior[Decision.HELD]
    me = castor(follower, d)
    leaving = ca.logic_and(mode > 0, current > shared[Shared.EXIT])
    coming = ca.logic_and(mode == 0, nearest > 0)
    distance = ca.sqrt((me[0] - leader[0]) ** 2 + (me[1] - leader[1]) ** 2)
    # A trail follower's shape is measured in its frame, as its law will measure it.
    l, psi = measured_shape(follower, leader, ca.vertcat(prior, frame), d)
    out = [prior[k] for k in range(SWITCH_MEMORY)]
    out[Decision.MODE] = ca.if_else(coming, nearest, ca.if_else(leaving, 0, mode))
    out[Decision.HELD] = ca.if_else(coming, distance, held)
    out[Decision.OFFSET_A] = ca.if_else(leaving, l - desired[0], prior[Decision.OFFSET_A])
    offset_psi = wrap_angle(psi - desired[1])
    out[Decision.OFFSET_B] = ca.if_else(leaving, offset_psi, prior[Decision.OFFSET_B])
    switched = ca.logic_or(coming, leaving)
    out[Decision.SINCE] = ca.if_else(switched, 0, prior[Decision.SINCE] + h)
    return ca.vertcat(*out)

"""Obstacle switching (the paper's Sec. 3): an l–ψ follower that comes near an obstacle switches
to l–l on its leader and the obstacle, and back once its place in the formation is clear.

Both thresholds apply to one measure: ``m``, the smaller of the distances from an obstacle's
surface to the follower's castor and to the place its l–ψ shape asks for. A follower in l–ψ
switches when ``m < distance`` for some obstacle (the nearest): it then holds its current
distance to its leader and a clearance ``clearance`` from the obstacle. It switches back when
``m > distance + hysteresis`` for that obstacle, which needs the held clearance above that exit
threshold (by default ``distance + 1.5 hysteresis``). After a switch back, switching again needs
``m`` to fall by a whole ``hysteresis``: no chattering. Modes change at the start of a step and
hold during it."""

from dataclasses import dataclass

import casadi as ca
from formation.control.model.unicycle import castor
from formation.control.model.validation import check, positive


@dataclass(frozen=True)
class Switching:
    """Thresholds (m) of obstacle switching; ``clearance`` defaults to
    ``distance + 1.5 hysteresis``."""

    distance: float
    hysteresis: float = 0.2
    clearance: float | None = None

    def __post_init__(self) -> None:
        positive(self.distance, "distance")
        positive(self.hysteresis, "hysteresis")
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


def surface_distance(point: ca.SX, obstacle: ca.SX) -> ca.SX:
    """Distance from ``point`` (2) to the surface of disc ``obstacle = [x, y, radius]``."""
    return ca.sqrt((point[0] - obstacle[0]) ** 2 + (point[1] - obstacle[1]) ** 2) - obstacle[2]


def measure(follower: ca.SX, leader: ca.SX, desired: ca.SX, d: ca.SX, obstacle: ca.SX) -> ca.SX:
    """Switching's measure ``m`` for one obstacle: the smaller of the distances from its
    surface to the follower's castor and to the place the follower's l–ψ shape asks for."""
    me = castor(follower, d)
    bearing = leader[2] + desired[1]
    spot = ca.vertcat(
        leader[0] + desired[0] * ca.cos(bearing), leader[1] + desired[0] * ca.sin(bearing)
    )
    return ca.fmin(surface_distance(me, obstacle), surface_distance(spot, obstacle))


def decide(
    mode: ca.SX,
    hold: ca.SX,
    current: ca.SX,
    nearest: ca.SX,
    follower: ca.SX,
    leader: ca.SX,
    d: ca.SX,
    leave: ca.SX,
) -> tuple[ca.SX, ca.SX]:
    """``(mode, hold)`` after one step's decision: ``mode`` is 0 for l–ψ and j + 1 for l–l on
    obstacle j, ``hold`` the distance to the leader held in l–l; ``current`` is the measure of
    the obstacle of ``mode`` (anything in mode 0), ``nearest`` the obstacle (j + 1) of the
    smallest measure below the entry distance (0: none), ``leave`` the exit distance."""
    me = castor(follower, d)
    leaving = ca.logic_and(mode > 0, current > leave)
    entering = ca.logic_and(mode == 0, nearest > 0)
    distance = ca.sqrt((me[0] - leader[0]) ** 2 + (me[1] - leader[1]) ** 2)
    new_mode = ca.if_else(entering, nearest, ca.if_else(leaving, 0, mode))
    return new_mode, ca.if_else(entering, distance, hold)

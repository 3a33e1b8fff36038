"""Staying well-behaved where the laws are not: a leader that stops or reverses, and an l–l
follower at its singular configuration.

Leader stop: the laws' internal dynamics (the follower's heading) need ``v_L > 0``. A follower
whose leader's speed stays below ``stop_speed`` for ``dwell`` seconds holds (shorter dips,
such as a leader's transient while it switches laws, are ridden out): ``ω = 0`` and
``v = α1 (l_d − l) cos γ / max(cos² γ, 1/4)``, which only moves its castor along its own
heading to restore the distance at the full rate α1 wherever |cos γ| ≥ 1/2 (it backs off a
reversing leader and stands still by a stopped one). It resumes its law once the leader's
speed exceeds ``2 stop_speed``.

l–l singularity: when ``|sin(γ1 − γ2)|`` falls below ``singular_enter`` (the castor near the line
through both leaders), the follower falls back to l–ψ on the nearer leader, steering to the
l–l shape's place on the side it came from (pushed off the line to at least
``1.5 singular_exit`` of that distance when the shape has no such place), and resumes l–l once
``|sin(γ1 − γ2)| > singular_exit`` both where it is and at the shape's place (the leaders
may have moved so that the shape has no regular place: then it stays in l–ψ)."""

from dataclasses import dataclass

import casadi as ca

from formation.control.interface.parameters import Shared
from formation.control.laws.lpsi import Relative
from formation.control.model.validation import check, non_negative, positive


@dataclass(frozen=True)
class Safety:
    """Thresholds of the leader-stop hold (m/s) and of the l–l singular fallback (on
    |sin(γ1 − γ2)|)."""

    stop_speed: float = Shared.STOP_SPEED.default
    dwell: float = Shared.DWELL.default
    singular_enter: float = Shared.SINGULAR_ENTER.default
    singular_exit: float = Shared.SINGULAR_EXIT.default

    def __post_init__(self) -> None:
        positive(self.stop_speed, "stop_speed")
        non_negative(self.dwell, "dwell")
        positive(self.singular_exit, "singular_exit")
        check(
            self.singular_exit < 1, "singular_exit", f"must be below 1 (got {self.singular_exit:g})"
        )
        positive(self.singular_enter, "singular_enter")
        check(
            self.singular_enter < self.singular_exit,
            "singular_enter",
            f"must be below singular_exit = {self.singular_exit:g} (got {self.singular_enter:g})",
        )

    def values(self) -> list[float]:
        return [self.stop_speed, self.dwell, self.singular_enter, self.singular_exit]


def hold_control(follower: ca.SX, leader: ca.SX, distance: ca.SX, params: ca.SX) -> ca.SX:
    """``[v, 0]`` restoring ``distance`` to a stopped or reversing leader along the follower's
    own heading; ``params = [d, α1, α2]``."""
    rel = Relative.of(follower, leader, params[0])
    reach = rel.cos_gamma / ca.fmax(rel.cos_gamma**2, 0.25)
    return ca.vertcat(params[1] * (distance - rel.l) * reach, 0)


def stop_transition(
    held: ca.SX, slow_for: ca.SX, leader_speed: ca.SX, thresholds: ca.SX, h: ca.SX
) -> tuple[ca.SX, ca.SX]:
    """``(held, slow_for)``: 1 while holding (else 0) and how long (s) the leader has been
    slow, after a step of ``h`` s; ``thresholds = [stop_speed, dwell]``. Enter once the speed
    has been below ``stop_speed`` for ``dwell``, leave above twice ``stop_speed``."""
    slow = leader_speed < thresholds[0]
    timer = ca.if_else(slow, slow_for + h, 0)
    entering = timer >= thresholds[1] - h / 2
    return ca.if_else(held > 0.5, leader_speed < 2 * thresholds[0], entering), timer


def singular_transition(
    flag: ca.SX,
    side: ca.SX,
    sin_gap: ca.SX,
    place_sin: ca.SX,
    distances: tuple[ca.SX, ca.SX],
    thresholds: ca.SX,
) -> tuple[ca.SX, ca.SX]:
    """``(flag, side)`` after this step's decision: ``flag`` 0 in l–l, 1 or 2 in l–ψ on leader
    1 or 2 (the nearer at entry); ``side`` the sign of sin(γ1 − γ2) at entry; ``place_sin``
    the |sin(γ1 − γ2)| at the l–l shape's place (0 where it has none);
    ``thresholds = [enter, exit]``."""
    entering = ca.logic_and(flag < 0.5, ca.fabs(sin_gap) < thresholds[0])
    clear = ca.logic_and(ca.fabs(sin_gap) > thresholds[1], place_sin > thresholds[1])
    leaving = ca.logic_and(flag > 0.5, clear)
    nearer = ca.if_else(distances[0] <= distances[1], 1, 2)
    new_flag = ca.if_else(entering, nearer, ca.if_else(leaving, 0, flag))
    new_side = ca.if_else(entering, ca.if_else(sin_gap < 0, -1, 1), side)
    return new_flag, new_side


def _ll_place(
    leader1: ca.SX, leader2: ca.SX, desired: ca.SX
) -> tuple[ca.SX, ca.SX, ca.SX, ca.SX, ca.SX]:
    """Where the castor is ``desired = [l1_d, l2_d]`` from two leaders: the unit vector
    ``(e_x, e_y)`` from leader 1 to leader 2, the distance ``along`` it of the place's foot,
    the place's offset from the line (0 where the two circles do not meet), and the leaders'
    distance."""
    ex, ey = leader2[0] - leader1[0], leader2[1] - leader1[1]
    span = ca.fmax(ca.sqrt(ex**2 + ey**2), 1e-9)
    l1, l2 = desired[0], desired[1]
    along = (l1**2 - l2**2 + span**2) / (2 * span)
    offset = ca.sqrt(ca.fmax(l1**2 - along**2, 0))
    return ex / span, ey / span, along, offset, span


def place_sine(leader1: ca.SX, leader2: ca.SX, desired: ca.SX) -> ca.SX:
    """|sin(γ1 − γ2)| at the place where the castor is ``desired`` from the two leaders (0
    where there is none)."""
    _, _, _, offset, span = _ll_place(leader1, leader2, desired)
    return span * offset / (desired[0] * desired[1])


def fallback_shape(
    leader1: ca.SX,
    leader2: ca.SX,
    desired: ca.SX,
    nearer: ca.SX,
    side: ca.SX,
    exit_threshold: ca.SX,
) -> ca.SX:
    """``[l_d, ψ_d]`` of l–ψ on leader ``nearer`` (1 or 2) to the place ``q`` where the castor
    is ``desired = [l1_d, l2_d]`` from the two leaders, on ``side`` of the line from leader 1
    to leader 2 (the sign of sin(γ1 − γ2) there), pushed off the line to at least
    ``1.5 exit_threshold`` of the shorter distance."""
    ex, ey, along, offset, _ = _ll_place(leader1, leader2, desired)
    offset = ca.fmax(offset, 1.5 * exit_threshold * ca.fmin(desired[0], desired[1]))
    # With the normal (e_y, −e_x), sin(γ1 − γ2) at q has the sign of ``side``.
    qx = leader1[0] + along * ex + side * offset * ey
    qy = leader1[1] + along * ey - side * offset * ex
    px = ca.if_else(nearer > 1.5, leader2[0], leader1[0])
    py = ca.if_else(nearer > 1.5, leader2[1], leader1[1])
    heading = ca.if_else(nearer > 1.5, leader2[2], leader1[2])
    distance = ca.sqrt((qx - px) ** 2 + (qy - py) ** 2)
    return ca.vertcat(distance, ca.atan2(qy - py, qx - px) - heading)

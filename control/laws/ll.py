"""The l–l law, eq. (7): a follower holds its distances to two leaders, or to a leader and an
obstacle.

Both distances run from a leader's axle centre to the follower's castor. Eq. (6) asks for
``v cos γi + d ω sin γi = Ai`` with ``Ai = αi (l_i^d − l_i) + v_i cos ψ_i`` (i = 1, 2), a linear
system of determinant ``sin(γ2 − γ1)``. Solving it by Cramer's rule gives ``v`` without the
paper's ``1/cos γ1``. The determinant vanishes when the castor lies on the line through both
leaders, a true singularity of the law: its value ``sin(γ1 − γ2)`` is returned beside the
control, and the division is guarded by ``SINGULAR_SIN_GAP`` so that it stays finite while the
caller reports the configuration.
"""

import casadi as ca

from formation.control.laws.lpsi import Relative
from formation.control.laws.slots import Obstacle
from formation.control.laws.switching import nearest_point
from formation.control.model.unicycle import castor

SINGULAR_SIN_GAP = 1e-9
"""Smallest |sin(γ1 − γ2)| divided by; smaller values are singular configurations."""


def ll_control(
    follower: ca.SX,
    leader1: ca.SX,
    velocity1: ca.SX,
    leader2: ca.SX,
    velocity2: ca.SX,
    desired: ca.SX,
    params: ca.SX,
    rate: ca.SX | None = None,
) -> tuple[ca.SX, ca.SX]:
    """``([v, ω], sin(γ1 − γ2))`` of the l–l law; ``desired = [l1_d, l2_d]``,
    ``params = [d, α1, α2]``, ``rate = [l̇1_d, l̇2_d]`` fed forward (l̇i = αi (li_d − li) +
    l̇i_d)."""
    d, alpha1, alpha2 = params[0], params[1], params[2]
    one = Relative.of(follower, leader1, d)
    two = Relative.of(follower, leader2, d)
    a1 = alpha1 * (desired[0] - one.l) + velocity1[0] * one.cos_psi
    a2 = alpha2 * (desired[1] - two.l) + velocity2[0] * two.cos_psi
    if rate is not None:
        a1, a2 = a1 + rate[0], a2 + rate[1]
    sin_gap = one.sin_gamma * two.cos_gamma - one.cos_gamma * two.sin_gamma
    guarded = ca.if_else(
        ca.fabs(sin_gap) < SINGULAR_SIN_GAP,
        ca.if_else(sin_gap < 0, -SINGULAR_SIN_GAP, SINGULAR_SIN_GAP),
        sin_gap,
    )
    v = (a2 * one.sin_gamma - a1 * two.sin_gamma) / guarded
    w = (a1 * two.cos_gamma - a2 * one.cos_gamma) / (d * guarded)
    return ca.vertcat(v, w), sin_gap


def ll_obstacle_control(
    follower: ca.SX,
    leader: ca.SX,
    leader_velocity: ca.SX,
    obstacle: ca.SX,
    desired: ca.SX,
    params: ca.SX,
    rate: ca.SX | None = None,
) -> tuple[ca.SX, ca.SX]:
    """l–l on a leader and an obstacle (a :class:`~formation.control.laws.slots.Obstacle`
    row: a disc or a wall), the obstacle's point nearest the castor a stationary leader (its
    distance's gradient is the surface normal there, so the law's l̇2 is the true one).

    ``desired = [l_d, clearance_d]``: the distance to the leader and the distance from the
    obstacle's surface to the castor; ``rate`` their rates."""
    still = ca.SX.zeros(2)
    q = nearest_point(castor(follower, params[0]), obstacle)
    centre = ca.vertcat(q[0], q[1], 0)
    target = ca.vertcat(desired[0], desired[1] + obstacle[Obstacle.RADIUS])
    return ll_control(follower, leader, leader_velocity, centre, still, target, params, rate)


def ll_function(name: str = "formation_ll") -> ca.Function:
    """The l–l law as a CasADi function ``(pose, leader1_pose, leader1_velocity, leader2_pose,
    leader2_velocity, desired, params) -> ([v, ω], sin_gap)``."""
    follower = ca.SX.sym("pose", 3)
    leader1 = ca.SX.sym("leader1_pose", 3)
    velocity1 = ca.SX.sym("leader1_velocity", 2)
    leader2 = ca.SX.sym("leader2_pose", 3)
    velocity2 = ca.SX.sym("leader2_velocity", 2)
    desired = ca.SX.sym("desired", 2)
    params = ca.SX.sym("params", 3)
    u, sin_gap = ll_control(follower, leader1, velocity1, leader2, velocity2, desired, params)
    return ca.Function(
        name,
        [follower, leader1, velocity1, leader2, velocity2, desired, params],
        [u, sin_gap],
        [
            "pose",
            "leader1_pose",
            "leader1_velocity",
            "leader2_pose",
            "leader2_velocity",
            "desired",
            "params",
        ],
        ["velocity", "sin_gap"],
    )

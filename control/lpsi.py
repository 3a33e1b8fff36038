"""The l–ψ law, eq. (3): a follower holds distance l and bearing ψ to one leader.

``l`` runs from the leader's axle centre to the follower's castor and ``ψ`` is the bearing of
the castor in the leader's frame. Writing ``A = α1 (l_d − l) + v_L cos ψ`` and
``B = α2 l (ψ_d − ψ) − v_L sin ψ + l ω_L``, eq. (2) asks for ``v cos γ + d ω sin γ = A`` and
``−v sin γ + d ω cos γ = B``: a rotation by ``γ = θ_L + ψ − θ_f``, inverted by its transpose.
This form has no ``1/cos γ`` and equals the paper's wherever that is defined.
"""

import casadi as ca

from control.unicycle import castor, wrap_angle


def lpsi_shape(follower: ca.SX, leader: ca.SX, d: ca.SX) -> tuple[ca.SX, ca.SX, ca.SX]:
    """``(l, ψ, γ)`` of a follower pose relative to a leader pose; ψ is wrapped to (−π, π]."""
    r = castor(follower, d) - leader[:2]
    length = ca.sqrt(r[0] ** 2 + r[1] ** 2)
    direction = ca.atan2(r[1], r[0])
    return length, wrap_angle(direction - leader[2]), direction - follower[2]


def lpsi_control(
    follower: ca.SX,
    leader: ca.SX,
    leader_velocity: ca.SX,
    desired: ca.SX,
    params: ca.SX,
) -> ca.SX:
    """``[v, ω]`` of the l–ψ law; ``desired = [l_d, ψ_d]``, ``params = [d, α1, α2]``."""
    d, alpha1, alpha2 = params[0], params[1], params[2]
    length, psi, gamma = lpsi_shape(follower, leader, d)
    v_leader, w_leader = leader_velocity[0], leader_velocity[1]
    a = alpha1 * (desired[0] - length) + v_leader * ca.cos(psi)
    b = alpha2 * length * wrap_angle(desired[1] - psi) - v_leader * ca.sin(psi) + length * w_leader
    v = a * ca.cos(gamma) - b * ca.sin(gamma)
    w = (a * ca.sin(gamma) + b * ca.cos(gamma)) / d
    return ca.vertcat(v, w)


def lpsi_function(name: str = "formation_lpsi") -> ca.Function:
    """The l–ψ law as a CasADi function ``(pose, leader_pose, leader_velocity, desired, params)
    -> [v, ω]``."""
    follower = ca.SX.sym("pose", 3)
    leader = ca.SX.sym("leader_pose", 3)
    leader_velocity = ca.SX.sym("leader_velocity", 2)
    desired = ca.SX.sym("desired", 2)
    params = ca.SX.sym("params", 3)
    u = lpsi_control(follower, leader, leader_velocity, desired, params)
    return ca.Function(
        name,
        [follower, leader, leader_velocity, desired, params],
        [u],
        ["pose", "leader_pose", "leader_velocity", "desired", "params"],
        ["velocity"],
    )

"""The l–ψ law, eq. (3): a follower holds distance l and bearing ψ to one leader.

``l`` runs from the leader's axle centre to the follower's castor and ``ψ`` is the bearing of
the castor in the leader's frame. Writing ``A = α1 (l_d − l) + v_L cos ψ`` and
``B = α2 l (ψ_d − ψ) − v_L sin ψ + l ω_L``, eq. (2) asks for ``v cos γ + d ω sin γ = A`` and
``−v sin γ + d ω cos γ = B``: a rotation by ``γ = θ_L + ψ − θ_f``, inverted by its transpose.
This form has no ``1/cos γ`` and equals the paper's wherever that is defined.
"""

from dataclasses import dataclass

import casadi as ca

from formation.control.model.unicycle import castor, wrap_angle


def lpsi_shape(follower: ca.SX, leader: ca.SX, d: ca.SX) -> tuple[ca.SX, ca.SX, ca.SX]:
    """``(l, ψ, γ)`` of a follower pose relative to a leader pose; ψ is wrapped to (−π, π].
    For reading the shape; the laws use :class:`Relative`, which needs no inverse
    trigonometry."""
    r = castor(follower, d) - leader[:2]
    length = ca.sqrt(r[0] ** 2 + r[1] ** 2)
    direction = ca.atan2(r[1], r[0])
    return length, wrap_angle(direction - leader[2]), direction - follower[2]


def heading(pose: ca.SX) -> tuple[ca.SX, ca.SX]:
    """cos θ and sin θ of a pose ``[x, y, θ]``, or as given after θ in ``[x, y, θ, cos θ,
    sin θ]`` (the engine's stage kernels take them so, computed once a robot and RK4 stage)."""
    if pose.numel() == 5:
        return pose[3], pose[4]
    return ca.cos(pose[2]), ca.sin(pose[2])


@dataclass(frozen=True)
class Relative:
    """A follower's castor seen from a leader's axle centre, without inverse trigonometry:
    the distance ``l`` and the cosines and sines of the bearing ψ and of γ = θ_L + ψ − θ_F,
    from the relative vector ``r`` by dot and cross products. ``r`` is kept for the bearing
    error."""

    l: ca.SX
    cos_psi: ca.SX
    sin_psi: ca.SX
    cos_gamma: ca.SX
    sin_gamma: ca.SX
    rx: ca.SX
    ry: ca.SX
    cos_leader: ca.SX
    sin_leader: ca.SX

    @classmethod
    def of(cls, follower: ca.SX, leader: ca.SX, d: ca.SX) -> "Relative":
        cf, sf = heading(follower)
        cl, sl = heading(leader)
        rx = follower[0] + d * cf - leader[0]
        ry = follower[1] + d * sf - leader[1]
        length = ca.sqrt(rx**2 + ry**2)
        return cls(
            l=length,
            cos_psi=(rx * cl + ry * sl) / length,
            sin_psi=(ry * cl - rx * sl) / length,
            cos_gamma=(rx * cf + ry * sf) / length,
            sin_gamma=(ry * cf - rx * sf) / length,
            rx=rx,
            ry=ry,
            cos_leader=cl,
            sin_leader=sl,
        )

    def bearing_error(self, desired: ca.SX) -> ca.SX:
        """ψ_d − ψ wrapped to (−π, π], by one atan2 (its arguments need not be normalised), of
        a shape ``[l_d, ψ_d]``, or ``[l_d, ψ_d, cos ψ_d, sin ψ_d]`` (as the engine's stage
        kernels take it)."""
        along = self.rx * self.cos_leader + self.ry * self.sin_leader
        across = self.ry * self.cos_leader - self.rx * self.sin_leader
        if desired.numel() == 4:
            cd, sd = desired[2], desired[3]
        else:
            cd, sd = ca.cos(desired[1]), ca.sin(desired[1])
        return ca.atan2(sd * along - cd * across, cd * along + sd * across)


@dataclass(frozen=True)
class Frame:
    """Where a bearing is measured from, when not the leader's own axle and heading: an origin
    ``(x, y)`` with a heading, the origin's velocity along and across that heading (m/s), and
    the heading's rate (rad/s). The trail law's (:mod:`formation.control.laws.trail`)."""

    x: ca.SX
    y: ca.SX
    heading: ca.SX
    along: ca.SX
    across: ca.SX
    turn: ca.SX

    @classmethod
    def of_leader(cls, leader: ca.SX, velocity: ca.SX) -> "Frame":
        """The leader's own axle and heading, moving as a unicycle does (nothing across)."""
        return cls(leader[0], leader[1], leader[2], velocity[0], ca.SX(0.0), velocity[1])


def lpsi_control(
    follower: ca.SX,
    leader: ca.SX,
    leader_velocity: ca.SX,
    desired: ca.SX,
    params: ca.SX,
    rate: ca.SX | None = None,
    frame: Frame | None = None,
) -> ca.SX:
    """``[v, ω]`` of the l–ψ law; ``desired = [l_d, ψ_d]``, ``params = [d, α1, α2]``, and
    ``rate = [l̇_d, ψ̇_d]`` the desired shape's rate, fed forward so that the errors decay as
    exp(−α t) while the shape changes too (l̇ = α1 (l_d − l) + l̇_d, ψ̇ = α2 (ψ_d − ψ) + ψ̇_d).

    With a ``frame``, l and ψ are measured from its origin and heading instead of the leader's
    axle and heading (``leader`` and ``leader_velocity`` then unused): the origin's velocity
    may have a component across the heading, and the heading turns at the frame's rate."""
    d, alpha1, alpha2 = params[0], params[1], params[2]
    # The leader's own frame has no velocity across it: CasADi drops those terms, so plain
    # l–ψ builds the very expression it did before frames existed.
    origin = leader if frame is None else ca.vertcat(frame.x, frame.y, frame.heading)
    frame = Frame.of_leader(leader, leader_velocity) if frame is None else frame
    rel = Relative.of(follower, origin, d)
    a = alpha1 * (desired[0] - rel.l) + frame.along * rel.cos_psi + frame.across * rel.sin_psi
    b = alpha2 * rel.l * rel.bearing_error(desired) - frame.along * rel.sin_psi
    b = b + frame.across * rel.cos_psi + rel.l * frame.turn
    if rate is not None:
        a = a + rate[0]
        b = b + rel.l * rate[1]
    v = a * rel.cos_gamma - b * rel.sin_gamma
    w = (a * rel.sin_gamma + b * rel.cos_gamma) / d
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

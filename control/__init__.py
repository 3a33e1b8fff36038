"""Followers of a formation: the unicycle model, the l–ψ and l–l laws, the formation graph
and the closed-loop rollout.

Conventions (see README): SI units, angles in radians, poses ``[x, y, theta]``; a robot's castor
is ``c = p + d (cos theta, sin theta)``; a follower's shape variables are measured from the
leader's axle centre to the follower's castor,
``c_f = p_L + l (cos(theta_L + psi), sin(theta_L + psi))``.
"""

from control.closed_loop import ClosedLoop
from control.formation import Follower, Formation, LLaw, LObstacleLaw, LPsiLaw
from control.leader import LeaderMotion, SegmentMotion
from control.obstacles import Disc
from control.rollout import Simulator, Trajectory, simulate
from control.switching import LAWS, Switching

__all__ = [
    "LAWS",
    "ClosedLoop",
    "Disc",
    "Follower",
    "Formation",
    "LLaw",
    "LObstacleLaw",
    "LPsiLaw",
    "LeaderMotion",
    "SegmentMotion",
    "Simulator",
    "Switching",
    "Trajectory",
    "simulate",
]

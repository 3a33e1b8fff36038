"""Followers of a formation: the unicycle model, the l–ψ and l–l laws, the formation graph
and the closed-loop rollout.

Conventions (see README): SI units, angles in radians, poses ``[x, y, theta]``; a robot's castor
is ``c = p + d (cos theta, sin theta)``; a follower's shape variables are measured from the
leader's axle centre to the follower's castor,
``c_f = p_L + l (cos(theta_L + psi), sin(theta_L + psi))``.
"""

from formation.control.engine.settings import LoopSettings
from formation.control.engine.simulator import Simulator, simulate
from formation.control.engine.trajectory import Trajectory
from formation.control.laws.switching import Switching
from formation.control.model.formation import (
    Follower,
    Formation,
    LLaw,
    LObstacleLaw,
    LPsiLaw,
    TrailLaw,
)
from formation.control.model.leader import LeaderMotion, SegmentMotion
from formation.control.model.modes import Mode
from formation.control.model.obstacles import Disc
from formation.control.rollout import Body, Events, RolloutResult, rollout

__all__ = [
    "Body",
    "Disc",
    "Events",
    "Follower",
    "Formation",
    "LLaw",
    "LObstacleLaw",
    "LPsiLaw",
    "LeaderMotion",
    "LoopSettings",
    "Mode",
    "RolloutResult",
    "SegmentMotion",
    "Simulator",
    "Switching",
    "TrailLaw",
    "Trajectory",
    "rollout",
    "simulate",
]

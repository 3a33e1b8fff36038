"""Followers of a formation: the unicycle model, the l–ψ and l–l laws, the formation graph
and the closed-loop rollout.

Conventions (see README): SI units, angles in radians, poses ``[x, y, theta]``; a robot's castor
is ``c = p + d (cos theta, sin theta)``; a follower's shape variables are measured from the
leader's axle centre to the follower's castor,
``c_f = p_L + l (cos(theta_L + psi), sin(theta_L + psi))``.

Its names are imported when first used: importing one of its modules imports no other.
"""

import importlib

# As in formation/__init__.py: not typing.TYPE_CHECKING (type checkers read any constant of
# this name as true).
TYPE_CHECKING = False

_HOMES = {
    "Body": "formation.control.rollout",
    "Disc": "formation.control.model.obstacles",
    "Events": "formation.control.rollout",
    "Follower": "formation.control.model.formation",
    "Formation": "formation.control.model.formation",
    "LLaw": "formation.control.model.formation",
    "LObstacleLaw": "formation.control.model.formation",
    "LPsiLaw": "formation.control.model.formation",
    "LeaderMotion": "formation.control.model.leader",
    "LoopSettings": "formation.control.engine.settings",
    "Mode": "formation.control.model.modes",
    "RolloutResult": "formation.control.rollout",
    "SegmentMotion": "formation.control.model.leader",
    "Simulator": "formation.control.engine.simulator",
    "Switching": "formation.control.laws.switching",
    "TrailLaw": "formation.control.model.formation",
    "Trajectory": "formation.control.engine.trajectory",
    "rollout": "formation.control.rollout",
    "simulate": "formation.control.engine.simulator",
}

if TYPE_CHECKING:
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


def __getattr__(name: str) -> object:
    if name in _HOMES:
        return getattr(importlib.import_module(_HOMES[name]), name)
    raise AttributeError(f"module {__name__!r} has no attribute {name!r}")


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

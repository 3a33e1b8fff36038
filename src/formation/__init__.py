"""formation: plan and control formations of nonholonomic mobile robots (Desai, Ostrowski &
Kumar, ICRA 1998).

One import root: ``formation.planner`` (the lead robot's optimal control), ``formation.control``
(the followers' laws and the rollout) and ``formation.scenarios`` (scenario files, the run
pipeline and the ``formation`` command). The names a user needs first are here, imported when
first used, so that ``import formation`` and ``formation --version`` stay quick.
"""

import importlib

# Not `typing.TYPE_CHECKING`: importing typing takes 15 ms, and this module runs before the
# command can take over Ctrl-C (type checkers read any constant of this name as true).
TYPE_CHECKING = False

_HOMES = {
    "Disc": "formation.control",
    "Follower": "formation.control",
    "Formation": "formation.control",
    "LLaw": "formation.control",
    "LPsiLaw": "formation.control",
    "TrailLaw": "formation.control",
    "SegmentMotion": "formation.control",
    "Simulator": "formation.control",
    "simulate": "formation.control",
    "Planner": "formation.planner",
    "PlanningProblem": "formation.planner",
    "plan": "formation.planner",
    "load_scenario": "formation.scenarios",
    "run": "formation.scenarios",
}

if TYPE_CHECKING:
    from typing import Any

    __version__: str
    from formation.control import (
        Disc,
        Follower,
        Formation,
        LLaw,
        LPsiLaw,
        SegmentMotion,
        Simulator,
        TrailLaw,
        simulate,
    )
    from formation.planner import Planner, PlanningProblem, plan
    from formation.scenarios import load_scenario, run


def _version() -> str:
    from importlib import metadata

    try:
        return metadata.version("formation")
    except metadata.PackageNotFoundError:  # a checkout that was never installed
        return "0+unknown"


def __getattr__(name: str) -> "Any":
    if name == "__version__":
        return _version()
    if name in _HOMES:
        return getattr(importlib.import_module(_HOMES[name]), name)
    raise AttributeError(f"module 'formation' has no attribute {name!r}")


__all__ = [
    "Disc",
    "Follower",
    "Formation",
    "LLaw",
    "LPsiLaw",
    "Planner",
    "PlanningProblem",
    "SegmentMotion",
    "Simulator",
    "TrailLaw",
    "__version__",
    "load_scenario",
    "plan",
    "run",
    "simulate",
]

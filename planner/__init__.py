"""The lead robot's optimal motion: a minimum-norm, obstacle-avoiding direct-collocation plan
solved by Fatrop (the stage structure exploited) or Ipopt, through CasADi.

Its names are imported when first used: importing one of its modules imports no other.
"""

import importlib

# As in formation/__init__.py: not typing.TYPE_CHECKING (type checkers read any constant of
# this name as true).
TYPE_CHECKING = False

_HOMES = {
    "Mesh": "formation.planner.problem",
    "PlanError": "formation.planner.solve",
    "PlanResult": "formation.planner.result",
    "Planner": "formation.planner.solve",
    "PlanningProblem": "formation.planner.problem",
    "Solver": "formation.planner.solvers",
    "plan": "formation.planner.solve",
}

if TYPE_CHECKING:
    from formation.planner.problem import Mesh, PlanningProblem
    from formation.planner.result import PlanResult
    from formation.planner.solve import PlanError, Planner, plan
    from formation.planner.solvers import Solver


def __getattr__(name: str) -> object:
    if name in _HOMES:
        return getattr(importlib.import_module(_HOMES[name]), name)
    raise AttributeError(f"module {__name__!r} has no attribute {name!r}")


__all__ = ["Mesh", "PlanError", "PlanResult", "Planner", "PlanningProblem", "Solver", "plan"]

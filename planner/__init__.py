"""The lead robot's optimal motion: a minimum-norm, obstacle-avoiding direct-collocation plan
solved by CasADi/Ipopt."""

from planner.problem import Mesh, PlanningProblem
from planner.result import PlanResult
from planner.solve import PlanError, Planner, plan

__all__ = ["Mesh", "PlanError", "PlanResult", "Planner", "PlanningProblem", "plan"]

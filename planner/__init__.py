"""The lead robot's optimal motion: a minimum-norm, obstacle-avoiding direct-collocation plan
solved by CasADi/Ipopt."""

from formation.planner.problem import Mesh, PlanningProblem
from formation.planner.result import PlanResult
from formation.planner.solve import PlanError, Planner, plan

__all__ = ["Mesh", "PlanError", "PlanResult", "Planner", "PlanningProblem", "plan"]

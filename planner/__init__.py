"""The lead robot's optimal motion: a minimum-norm, obstacle-avoiding direct-collocation plan
solved by Fatrop (the stage structure exploited) or Ipopt, through CasADi."""

from formation.planner.problem import Mesh, PlanningProblem
from formation.planner.result import PlanResult
from formation.planner.solve import PlanError, Planner, plan
from formation.planner.solvers import Solver

__all__ = ["Mesh", "PlanError", "PlanResult", "Planner", "PlanningProblem", "Solver", "plan"]

"""Scenario files, their validation, the run pipeline and the ``formation`` command."""

from scenarios.errors import ScenarioError
from scenarios.load import builtin_names, load_scenario, loads_scenario
from scenarios.pipeline import RunResult, Summary, run, write_run
from scenarios.schema import Robot, Scenario

__all__ = [
    "Robot",
    "RunResult",
    "Scenario",
    "ScenarioError",
    "Summary",
    "builtin_names",
    "load_scenario",
    "loads_scenario",
    "run",
    "write_run",
]

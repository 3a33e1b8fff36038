"""Scenario files, their validation, the run pipeline and the ``formation`` command."""

from formation.scenarios.errors import ScenarioError
from formation.scenarios.load import builtin_names, load_scenario, loads_scenario
from formation.scenarios.pipeline import RunResult, Summary, run, write_run
from formation.scenarios.schema import Robot, Scenario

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

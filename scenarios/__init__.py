"""Scenario files, their validation, the run pipeline and the ``formation`` command."""

from formation.scenarios.errors import ScenarioError
from formation.scenarios.load import builtin_names, load_scenario, loads_scenario
from formation.scenarios.output import write_run
from formation.scenarios.pipeline import RunResult, run
from formation.scenarios.scenario import Robot, Scenario
from formation.scenarios.summary import Summary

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

"""Scenario files, their validation, the run pipeline and the ``formation`` command."""

from formation.scenarios.jobs.pipeline import RunResult, run
from formation.scenarios.report.output import write_run
from formation.scenarios.report.summary import Summary
from formation.scenarios.spec.errors import ScenarioError
from formation.scenarios.spec.load import builtin_names, load_scenario, loads_scenario
from formation.scenarios.spec.scenario import Robot, Scenario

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

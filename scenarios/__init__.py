"""Scenario files, their validation, the run pipeline and the ``formation`` command.

Its names are imported when first used: importing one of its modules imports no other.
"""

import importlib

# As in formation/__init__.py: not typing.TYPE_CHECKING (type checkers read any constant of
# this name as true).
TYPE_CHECKING = False

_HOMES = {
    "Robot": "formation.scenarios.spec.scenario",
    "RunResult": "formation.scenarios.jobs.pipeline",
    "Scenario": "formation.scenarios.spec.scenario",
    "ScenarioError": "formation.scenarios.spec.errors",
    "Summary": "formation.scenarios.report.summary",
    "builtin_names": "formation.scenarios.spec.load",
    "load_scenario": "formation.scenarios.spec.load",
    "loads_scenario": "formation.scenarios.spec.load",
    "run": "formation.scenarios.jobs.pipeline",
    "write_run": "formation.scenarios.report.output",
}

if TYPE_CHECKING:
    from formation.scenarios.jobs.pipeline import RunResult, run
    from formation.scenarios.report.output import write_run
    from formation.scenarios.report.summary import Summary
    from formation.scenarios.spec.errors import ScenarioError
    from formation.scenarios.spec.load import builtin_names, load_scenario, loads_scenario
    from formation.scenarios.spec.scenario import Robot, Scenario


def __getattr__(name: str) -> object:
    if name in _HOMES:
        return getattr(importlib.import_module(_HOMES[name]), name)
    raise AttributeError(f"module {__name__!r} has no attribute {name!r}")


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

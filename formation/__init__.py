"""formation: plan and control formations of nonholonomic mobile robots (Desai, Ostrowski &
Kumar, ICRA 1998).

One import root: ``formation.planner`` (the lead robot's optimal control), ``formation.control``
(the followers' laws and the rollout) and ``formation.scenarios`` (scenario files, the run
pipeline and the ``formation`` command). The names a user needs first are here.
"""

from importlib import metadata
from pathlib import Path

_checkout = Path(__file__).resolve().parent.parent
if (_checkout / "pyproject.toml").is_file() and (_checkout / "control" / "__init__.py").is_file():
    # Run from a source checkout (``python -m pytest`` puts it first on sys.path): the
    # subpackages are the folders beside this one, as the install maps them.
    __path__.append(str(_checkout))

try:
    __version__ = metadata.version("formation")
except metadata.PackageNotFoundError:  # a checkout that was never installed
    __version__ = "0+unknown"

from formation.control import (  # noqa: E402
    Disc,
    Follower,
    Formation,
    LLaw,
    LPsiLaw,
    SegmentMotion,
    Simulator,
    simulate,
)
from formation.planner import Planner, PlanningProblem, plan  # noqa: E402
from formation.scenarios import load_scenario, run  # noqa: E402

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
    "__version__",
    "load_scenario",
    "plan",
    "run",
    "simulate",
]

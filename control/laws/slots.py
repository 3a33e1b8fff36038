"""The named slots of the vectors the kernels take, as the laws index them: a view of the
interface's one definition (:mod:`formation.control.interface`)."""

from formation.control.interface.memory import (
    DECISIONS,
    NO_COMMAND,
    NO_RAMP,
    SWITCH_MEMORY,
    TRAIL_LINKS,
    Block,
    Decision,
)
from formation.control.interface.obstacle import OBSTACLE, Obstacle
from formation.control.interface.parameters import NO_LIMIT, SHARED, Shared
from formation.control.interface.signals import DESIRED

__all__ = [
    "DECISIONS",
    "DESIRED",
    "NO_COMMAND",
    "NO_LIMIT",
    "NO_RAMP",
    "OBSTACLE",
    "SHARED",
    "SWITCH_MEMORY",
    "TRAIL_LINKS",
    "Block",
    "Decision",
    "Obstacle",
    "Shared",
]

"""What the exported step returns (``FORMATION_<name>``), each with its meaning and what the
caller does about it. The header's enum, the generated README's list and the example's handling
(``templates/follower.c.in``, tested against it) all come from this table."""

import enum


class Response(enum.Enum):
    """What a caller does on a status."""

    COMMAND = enum.auto()
    """Apply the command."""
    HOLD = enum.auto()
    """This tick's numbers were refused: hold the last command a moment, then brake."""
    STOP = enum.auto()
    """The follower or the state is wrong, not the world: stop, fix the set-up, init again."""


class Status(enum.IntEnum):
    """The step's statuses, by value. Appended only: a status keeps its number. Every status
    but OK leaves the state and the command as they were."""

    doc: str
    response: Response

    def __new__(cls, doc: str, response: Response) -> "Status":
        index = len(cls.__members__)
        member = int.__new__(cls, index)
        member._value_ = index
        member.doc, member.response = doc, response
        return member

    OK = "the command was computed and the state advanced", Response.COMMAND
    ERROR_NULL = "a pointer argument is NULL", Response.STOP
    ERROR_CONFIG = "config is not a FORMATION_CONFIG_* value", Response.STOP
    ERROR_TICK = (
        "tick is not in (0, FORMATION_MAX_TICK] seconds, or is too long for the gains "
        "(alpha1 * tick or alpha2 * tick >= 2: their error dynamics diverge)",
        Response.STOP,
    )
    ERROR_NUMBER = (
        "gains (d, alpha1, alpha2 > 0), own_obstacle or held is out of range",
        Response.STOP,
    )
    ERROR_OBSTACLES = "obstacle_count is out of range or obstacles is NULL", Response.HOLD
    ERROR_KERNEL = "a kernel failed", Response.HOLD
    ERROR_PARAMETER = (
        "a shared[] or filter[] number is not finite or the limits or thresholds disagree",
        Response.STOP,
    )
    ERROR_MEASUREMENT = "a measured number is not finite or out of sane bounds", Response.HOLD
    ERROR_COMMAND = "the command would leave sane bounds; nothing was changed", Response.HOLD
    ERROR_STATE = (
        "the state holds a non-finite number: it was not made by init and step",
        Response.STOP,
    )
    ERROR_NEIGHBOURS = (
        "neighbour_count is out of range or neighbours is NULL (the filter on)",
        Response.HOLD,
    )
    ERROR_DESIRED = (
        "desired holds a distance that is not > 0 (l; l-l's second, l-obstacle's clearance)",
        Response.HOLD,
    )

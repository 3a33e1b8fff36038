"""The exported controller's public structures (``formation_controller.h``), declared from the
interface: what a follower is, its state across ticks and what it measures at one. Their
numbers are ``formation_real`` (``double``, or ``float`` for ``--float``); their sizes are the
interface's, named by the header's macros. No CasADi type is in them."""

from formation.control.interface.signals import (
    GAINS_SIZE,
    POSE_SIZE,
    VELOCITY_SIZE,
    FollowerIn,
)
from formation.control.interface.structs import Access, Field, Scalar, Struct

_R, _INT, _READ = Scalar.REAL, Scalar.INT, Access.READ
_LEADERS = str(len((FollowerIn.LEADER, FollowerIn.SECOND_LEADER)))

FOLLOWER = Struct(
    "formation_follower",
    "One follower, fixed over a run.",
    (
        Field("config", _INT, "FORMATION_CONFIG_*: its law and decisions"),
        Field("gains", _R, "[d (m), alpha1, alpha2 (1/s)]", shape=(str(GAINS_SIZE),)),
        Field("own_obstacle", _R, "the l-obstacle law's obstacle", shape=("FORMATION_OBSTACLE",)),
        Field("shared", _R, "FORMATION_SHARED_*: limits, thresholds", shape=("FORMATION_SHARED",)),
        Field("tick", _R, "s: the control period"),
        Field(
            "filter",
            _R,
            "FORMATION_FILTER_*: the safety filter (all 0: off; ENABLED 1: on, MARGIN >= 0 m, "
            "GAIN > 0 1/s, PROJECTION > 0 m, RANGE > 0 m or FORMATION_NO_LIMIT, TURN > 0 m)",
            shape=("FORMATION_FILTER_PARAMS",),
        ),
    ),
)

STATE = Struct(
    "formation_state",
    "Its persistent state: the decisions held from tick to tick (switching's mode and "
    "hysteresis, the obstacle held, the ramp back, the stop hold, the singular fallback, the "
    "last command), and what the last tick reported. A failed call leaves it as it was; a "
    "slot outside its domain (FORMATION_DECISION_*'s [...]) is FORMATION_ERROR_STATE.",
    (
        Field("decisions", _R, "FORMATION_DECISION_*", shape=("FORMATION_DECISIONS",)),
        Field("sin_gap", _R, "l-l: sin(gamma1 - gamma2); 0 otherwise"),
        Field("mode", _R, "FORMATION_MODE_* the law ran"),
        Field("obstacle", _R, "the obstacle index used, -1: none"),
    ),
)

MEASUREMENT = Struct(
    "formation_measurement",
    "What it measures at a tick, all poses [x, y, theta] in one frame (its own will do).",
    (
        Field("pose", _R, "its own", shape=(str(POSE_SIZE),)),
        Field(
            "leader_pose",
            _R,
            "its leaders' (the second: zeros unless l-l)",
            shape=(_LEADERS, str(POSE_SIZE)),
        ),
        Field("leader_velocity", _R, "their [v, w]", shape=(_LEADERS, str(VELOCITY_SIZE))),
        Field(
            "desired",
            _R,
            "[a, b, da/dt, db/dt]: shape and its rate",
            shape=("FORMATION_DESIRED",),
        ),
        Field("obstacles", _R, "(obstacle_count, FORMATION_OBSTACLE)", _READ),
        Field("obstacle_count", _INT, "the rows of obstacles"),
        Field(
            "neighbours",
            _R,
            "for the safety filter: every other robot it senses, (neighbour_count, "
            "FORMATION_OTHER) rows [x, y, theta, v, w] (its pose and the command it last "
            "applied)",
            _READ,
        ),
        Field("neighbour_count", _INT, "the rows of neighbours"),
        Field(
            "obstacles_before",
            _R,
            "(obstacle_count, FORMATION_OBSTACLE): the obstacles one tick before (NULL: taken "
            "as still)",
            _READ,
        ),
    ),
)

PUBLIC_STRUCTS = (FOLLOWER, STATE, MEASUREMENT)
"""The header's structures, in the order it declares them."""

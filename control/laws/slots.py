"""The named slots of the vectors the kernels take: a follower's decisions, the numbers every
follower shares, an obstacle's row and a desired shape with its rate."""

import enum


class Decision(enum.IntEnum):
    """A follower's decisions, held over a step: the switching mode (0: its law, j + 1: the
    obstacle law on obstacle j) and the leader distance held there, the stop flag and the
    slow-leader timer (s), the singular fallback flag (0, or l–ψ on leader 1 or 2) and side,
    and the ramp after a switch back: the offsets of l and ψ it starts from and the time since
    the switch (s), and the command ``[v, ω]`` last applied (what acceleration limits move
    from; :data:`NO_COMMAND` before the first), and the trail law's frame: its heading at the
    step's start (rad), its rate over the step (rad/s), whether it is set (1; 0 until the
    first decision of a trail follower, which starts it at its leader's heading), its last
    link's heading at the step's start and its rate, and, from ``LINKS`` on, the headings of
    its :data:`TRAIL_LINKS` links at the step's end (rad)."""

    MODE = 0
    HELD = 1
    STOP = 2
    TIMER = 3
    FLAG = 4
    SIDE = 5
    OFFSET_A = 6
    OFFSET_B = 7
    SINCE = 8
    APPLIED_V = 9
    APPLIED_W = 10
    FRAME = 11
    FRAME_RATE = 12
    FRAME_SET = 13
    TAIL = 14
    TAIL_RATE = 15
    LINKS = 16


TRAIL_LINKS = 32
"""The links of a trail follower's frame (:mod:`formation.control.laws.trail`)."""
DECISIONS = Decision.LINKS + TRAIL_LINKS
NO_RAMP = 1e9
"""``SINCE`` of a follower that has not switched: its ramp long over."""
NO_COMMAND = 1e9
"""``APPLIED_V`` and ``APPLIED_W`` before the first command: nothing to limit a change from."""
NO_LIMIT = 1e300
"""Stands for an absent actuator limit (finite, so the C needs no infinity)."""


class Shared(enum.IntEnum):
    """The numbers every follower shares: limits (``V_MIN`` the reverse one), switching and
    safety thresholds, switching's ramp (its peak shape rate, m/s, and shortest duration, s),
    the robots' radius (m), whether switching measures the body (1) or the castor only
    (0), and the acceleration limits ``A_MAX`` (m/s²) and ``ALPHA_MAX`` (rad/s²)."""

    V_MAX = 0
    W_MAX = 1
    ENTER = 2
    EXIT = 3
    STOP_SPEED = 4
    DWELL = 5
    SINGULAR_ENTER = 6
    SINGULAR_EXIT = 7
    CLEARANCE = 8
    RAMP_RATE = 9
    RAMP_MIN = 10
    RADIUS = 11
    BODY = 12
    V_MIN = 13
    A_MAX = 14
    ALPHA_MAX = 15


SHARED = len(Shared)


class Obstacle(enum.IntEnum):
    """An obstacle's row: a rounded rectangle, its centre, its rounding radius, its half length
    and half width along and across its axis, and the axis' angle. A disc has no length or
    width; a wall no radius."""

    X = 0
    Y = 1
    RADIUS = 2
    HALF_LENGTH = 3
    HALF_WIDTH = 4
    ANGLE = 5


OBSTACLE = len(Obstacle)
DESIRED = 4
"""A desired shape and its rate: ``[a, b, ȧ, ḃ]`` (``[l, ψ]`` or ``[l1, l2]``)."""

"""The follower kernel's inputs and outputs, by position, each with its size and meaning: the
CasADi functions take their ``names_in``/``names_out`` from these, and the C driver fills its
pointer tables by the generated ``FORMATION_IN_*``/``FORMATION_OUT_*`` names."""

import enum

from formation.control.interface import memory, obstacle, parameters

POSE_SIZE = 3
"""A pose ``[x, y, theta]`` (m, m, rad)."""
VELOCITY_SIZE = 2
"""A velocity or command ``[v, w]`` (m/s, rad/s)."""
DESIRED_SIZE = DESIRED = 4
"""A desired shape and its rate: ``[a, b, ȧ, ḃ]`` (``[l, ψ]`` or ``[l1, l2]``)."""
GAINS_SIZE = 3
"""``[d (m), alpha1, alpha2 (1/s)]``."""
TRIG_SIZE = 2
"""An angle's ``[cos, sin]``."""


class Port(enum.IntEnum):
    """A kernel input or output: its position, its size and its meaning."""

    size: int
    doc: str

    def __new__(cls, size: int, doc: str) -> "Port":
        index = len(cls.__members__)
        port = int.__new__(cls, index)
        port._value_ = index
        port.size, port.doc = size, doc
        return port

    @property
    def label(self) -> str:
        """Its name as CasADi's ``names_in``/``names_out`` hold it."""
        return self.name.lower()


class FollowerIn(Port):
    """A follower kernel's inputs."""

    POSE = POSE_SIZE, "its own pose"
    LEADER = POSE_SIZE, "its (first) leader's pose"
    VELOCITY = VELOCITY_SIZE, "that leader's velocity"
    SECOND_LEADER = POSE_SIZE, "l-l's second leader's pose (zeros otherwise)"
    SECOND_VELOCITY = VELOCITY_SIZE, "its velocity (zeros otherwise)"
    DESIRED = DESIRED_SIZE, "the desired shape and its rate"
    GAINS = GAINS_SIZE, "the law's gains"
    OBSTACLE = obstacle.OBSTACLE, "the obstacle the law runs on (a row; zeros: none)"
    SHARED = parameters.SHARED, "the shared numbers"
    DECISIONS = memory.DECISIONS, "its memory at the step's start (its configuration's size)"
    H = 1, "s: the step"
    TAU = 1, "s: the RK4 stage's time into the step"


class FollowerOut(Port):
    """A follower kernel's outputs (a non-deciding call wants the command only)."""

    COMMAND = VELOCITY_SIZE, "[v, w]"
    SIN_GAP = 1, "l-l: sin(gamma1 - gamma2); 0 otherwise"
    DECIDED = memory.DECISIONS, "its memory after the step's decisions (as many slots)"
    MODE = 1, "the law it ran (a Mode code)"
    OBSTACLE_INDEX = 1, "the obstacle index it ran on, -1: none"


class StageIn(Port):
    """A stage kernel's inputs (the RK4 stages that decide nothing, and the deciding stage of
    a follower the driver calls directly): a follower kernel's, each pose followed by its
    heading's cosine and sine, and the desired bearing's cosine and sine at the stage."""

    POSE = POSE_SIZE, "its own pose"
    POSE_TRIG = TRIG_SIZE, "[cos, sin] of its heading"
    LEADER = POSE_SIZE, "its (first) leader's pose"
    LEADER_TRIG = TRIG_SIZE, "[cos, sin] of that leader's heading"
    VELOCITY = VELOCITY_SIZE, "that leader's velocity"
    SECOND_LEADER = POSE_SIZE, "l-l's second leader's pose (zeros otherwise)"
    SECOND_LEADER_TRIG = TRIG_SIZE, "[cos, sin] of its heading ([1, 0] otherwise)"
    SECOND_VELOCITY = VELOCITY_SIZE, "its velocity (zeros otherwise)"
    DESIRED = DESIRED_SIZE, "the desired shape and its rate"
    BEARING = TRIG_SIZE, "[cos, sin] of the desired bearing at the stage (psi + tau psi')"
    GAINS = GAINS_SIZE, "the law's gains"
    OBSTACLE = obstacle.OBSTACLE, "the obstacle the law runs on (a row; zeros: none)"
    SHARED = parameters.SHARED, "the shared numbers"
    DECISIONS = memory.DECISIONS, "its memory at the step's start (its configuration's size)"
    H = 1, "s: the step"
    TAU = 1, "s: the RK4 stage's time into the step"


class StageOut(Port):
    """A non-deciding stage kernel's output (a deciding one's are :class:`FollowerOut`)."""

    COMMAND = VELOCITY_SIZE, "[v, w]"


class MeasureIn(Port):
    """Obstacle switching's measure of one obstacle: its inputs."""

    POSE = POSE_SIZE, "the follower's pose"
    LEADER = POSE_SIZE, "its leader's pose"
    DESIRED = DESIRED_SIZE, "the desired shape and its rate"
    D = 1, "m: the castor offset (the gains' first)"
    OBSTACLE = obstacle.OBSTACLE, "the obstacle's row"
    SHARED = parameters.SHARED, "the shared numbers"


class MeasureOut(Port):
    """Obstacle switching's measure of one obstacle: its output."""

    MEASURE = 1, "m: the measure (below ENTER: near enough to switch)"


class DecideIn(Port):
    """Obstacle switching's decision from the measures: its inputs."""

    DECISIONS = memory.SWITCH_MEMORY, "the memory's prefix through switching's, before it"
    CURRENT = 1, "the held obstacle's measure (far: not measured)"
    NEAREST = 1, "the nearest obstacle under ENTER, j + 1 (0: none)"
    POSE = POSE_SIZE, "the follower's pose"
    LEADER = POSE_SIZE, "its leader's pose"
    DESIRED = DESIRED_SIZE, "the desired shape and its rate"
    D = 1, "m: the castor offset (the gains' first)"
    SHARED = parameters.SHARED, "the shared numbers"
    H = 1, "s: the tick"
    FRAME = memory.Block.FRAME.size, "a trail follower's frame (zeros otherwise: none set)"


class DecideOut(Port):
    """Obstacle switching's decision: its output."""

    DECIDED = memory.SWITCH_MEMORY, "the memory's prefix through switching's, after it"


class SenseIn(Port):
    """The sensing kernel's inputs: what a follower measures of a leader."""

    OWN = POSE_SIZE, "the follower's pose"
    OTHER = POSE_SIZE, "the leader's pose"
    NOISE = 2, "m, rad: the noise on the measured [l, psi]"
    D = 1, "m: the castor offset"


class SenseOut(Port):
    """The sensing kernel's output."""

    SEEN = POSE_SIZE, "the leader's pose as measured"


class EstimateIn(Port):
    """The velocity estimate's inputs: a pose now and one ``span`` seconds before."""

    NOW = POSE_SIZE, "the pose now"
    BEFORE = POSE_SIZE, "the pose span seconds before"
    SPAN = 1, "s: between them"


class EstimateOut(Port):
    """The velocity estimate's output."""

    ESTIMATE = VELOCITY_SIZE, "[v, w] the arc between them implies"


ARGS, RESULTS = len(FollowerIn), len(FollowerOut)
"""A follower kernel's inputs and outputs: the driver's pointer tables have this many slots."""
STAGE_ARGS, STAGE_RESULTS = len(StageIn), len(StageOut)
"""A stage kernel's inputs and outputs: the driver's stage tables have this many slots."""

MEASURED = (
    FollowerIn.POSE,
    FollowerIn.LEADER,
    FollowerIn.SECOND_LEADER,
    FollowerIn.VELOCITY,
    FollowerIn.SECOND_VELOCITY,
    FollowerIn.DESIRED,
)
"""What a follower measures at a tick, in ``formation_measurement``'s order (its pose, its two
leaders' poses, their velocities, the desired shape and rate)."""
MEASURED_SIZE = sum(port.size for port in MEASURED)


def measured_at(port: FollowerIn) -> slice:
    """Where ``port`` lies in a measurement row (:data:`MEASURED`)."""
    start = sum(p.size for p in MEASURED[: MEASURED.index(port)])
    return slice(start, start + port.size)

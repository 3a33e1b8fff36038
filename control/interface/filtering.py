"""The safety filter's kernels' inputs and outputs, by position (as :mod:`.signals` declares
the follower kernels'): ``filter`` makes a robot's command safe, ``clearance`` measures its
castor's clearance from one obstacle. The C controller fills their pointer tables by the
generated ``FORMATION_FILTER_IN_*``/``FORMATION_CLEARANCE_IN_*`` names."""

from formation.control.interface import obstacle, parameters
from formation.control.interface.signals import POSE_SIZE, VELOCITY_SIZE, Port
from formation.control.laws import barrier


class FilterIn(Port):
    """The safety filter kernel's inputs."""

    POSE = POSE_SIZE, "the robot's pose"
    NOMINAL = VELOCITY_SIZE, "[v, w] its law asks for"
    LAST = VELOCITY_SIZE, "[v, w] it applied span seconds ago (NO_COMMAND: none)"
    SPAN = 1, "s: since it applied last"
    NEIGHBOURS = (
        barrier.NEIGHBOUR * barrier.NEIGHBOURS,
        "the nearest robots (NEIGHBOUR_* rows)",
    )
    OBSTACLES = obstacle.OBSTACLE * barrier.OBSTACLES, "the nearest obstacles' rows"
    BEFORE = obstacle.OBSTACLE * barrier.OBSTACLES, "those rows obstacle_span seconds before"
    USED = barrier.OBSTACLES, "1 where an obstacle row is sensed"
    OBSTACLE_SPAN = 1, "s: between BEFORE and OBSTACLES"
    SHARED = parameters.SHARED, "the shared numbers"
    PARAMS = barrier.FILTER_PARAMS, "the filter's numbers (FORMATION_FILTER_*)"
    POSE_TRIG = 2, "cos and sin of the robot's heading"
    NEIGHBOUR_TRIG = 2 * barrier.NEIGHBOURS, "cos and sin of each neighbour row's heading"


class FilterOut(Port):
    """The safety filter kernel's outputs."""

    COMMAND = VELOCITY_SIZE, "[v, w] made safe"
    STATUS = 1, "what it did (FORMATION_FILTER_STATUS_*)"


class ScreenOut(Port):
    """The filter's fast-path kernels' outputs (they take the filter's inputs)."""

    COMMAND = VELOCITY_SIZE, "[v, w]: the filter's command where SAFE"
    STATUS = 1, "the filter's status where SAFE (FORMATION_FILTER_STATUS_*)"
    SAFE = 1, "1 where the nominal command meets every constraint as it is"


class ClearanceIn(Port):
    """The clearance kernel's inputs."""

    POSE = POSE_SIZE, "the robot's pose"
    OBSTACLE = obstacle.OBSTACLE, "the obstacle's row"
    PARAMS = barrier.FILTER_PARAMS, "the filter's numbers (FORMATION_FILTER_*)"


class ClearanceOut(Port):
    """The clearance kernel's output."""

    GAP = 1, "m: the castor's clearance"

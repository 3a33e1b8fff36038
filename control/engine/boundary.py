"""What a rollout's inputs must be before either backend sees them: every array's shape, every
count and index, the step. Both backends call :func:`check_rollout`, so the C driver and
CasADi's VM refuse the same input with the same ``ValueError``, and neither reads past a
buffer. (The C driver checks the sizes it is given once more, as named status codes.)"""

import enum
import math
import numbers
from typing import TYPE_CHECKING

import numpy as np
from numpy.typing import NDArray

from formation.control.engine.layout import FormationData

if TYPE_CHECKING:  # binding imports this module
    from formation.control.engine.binding import Sampling
from formation.control.laws.follower import configs
from formation.control.laws.sensing import NOISE_PER_LEADER, SLOTS
from formation.control.laws.slots import DESIRED, OBSTACLE, SHARED

NOISE = SLOTS * NOISE_PER_LEADER


class EngineStatus(enum.IntEnum):
    """What the C driver returns; its text is the reason."""

    OK = 0
    NO_MEMORY = 1
    KERNEL = 2
    SIZE = 3
    COUNT = 4
    STEP = 5
    ROWS = 6
    SAMPLING = 7
    INDEX = 8
    CODE = 9

    @property
    def why(self) -> str:
        return _WHY[self]


_WHY = {
    EngineStatus.OK: "the rollout ran",
    EngineStatus.NO_MEMORY: "the driver's work arrays could not be allocated",
    EngineStatus.KERNEL: "a kernel failed",
    EngineStatus.SIZE: "the problem's struct is not the driver's (another engine version)",
    EngineStatus.COUNT: "robots is not followers + 1, a count is negative or steps < 1",
    EngineStatus.STEP: "the step h is not a positive finite number",
    EngineStatus.ROWS: "desired or obstacle rows are neither one row nor one per step",
    EngineStatus.SAMPLING: "delay or window < 0, ticks < 1 or noise rows != steps + 1",
    EngineStatus.INDEX: "an order, kernel, switching or leader index is out of range",
    EngineStatus.CODE: "a kernel returned a mode or obstacle code out of range",
}


def check_steps(dt: object, steps: object) -> None:
    """``steps`` a positive integer and ``dt`` a positive finite number of seconds."""
    if isinstance(steps, bool) or not isinstance(steps, numbers.Integral) or steps < 1:
        raise ValueError(f"steps must be a positive integer, not {steps!r}")
    if (
        isinstance(dt, bool)
        or not isinstance(dt, numbers.Real)
        or not math.isfinite(float(dt))
        or float(dt) <= 0
    ):
        raise ValueError(f"dt must be a positive finite number of seconds, not {dt!r}")


def _shape(name: str, array: NDArray[np.generic], *shapes: tuple[int, ...]) -> None:
    if array.shape not in shapes:
        wanted = " or ".join(str(s) for s in shapes)
        raise ValueError(f"{name} must have shape {wanted}, not {array.shape}")


def check_data(data: FormationData) -> None:
    """A formation's index arrays: sizes that agree and indices in range."""
    f, r = data.followers, data.robots
    if f < 0 or r != f + 1:
        raise ValueError(f"a formation has robots = followers + 1, not {r} and {f}")
    _shape("order", data.order, (f,))
    _shape("kernel", data.kernel, (f,))
    _shape("leaders", data.leaders, (f, 2))
    _shape("switching", data.switching, (f,))
    _shape("gains", data.gains, (f, 3))
    _shape("own_obstacle", data.own_obstacle, (f, OBSTACLE))
    _shape("decisions", data.decisions, (f, data.memory))
    _shape("shared", data.shared, (SHARED,))
    if not np.array_equal(np.sort(data.order), np.arange(f)):
        raise ValueError("order must list every follower once")
    if f and not (data.kernel.min() >= 0 and data.kernel.max() < len(configs())):
        raise ValueError("a kernel index is out of range")
    if f and not np.all((data.switching == 0) | (data.switching == 1)):
        raise ValueError("switching must be 0 or 1")
    own = np.arange(1, f + 1)[:, None]
    if f and (
        np.any(data.leaders < -1) or np.any(data.leaders >= r) or np.any(data.leaders == own)
    ):
        raise ValueError("a leader index is out of range or the follower itself")


def check_rollout(
    data: FormationData,
    pose0: NDArray[np.float64],
    lead: NDArray[np.float64],
    desired: NDArray[np.float64],
    obstacles: NDArray[np.float64],
    h: float,
    sampling: "Sampling | None" = None,
) -> None:
    """The rollout of ``data`` from ``pose0`` (R, 3) driven by ``lead`` (steps, 6), with
    ``desired`` (F, 4) or (steps, F, 4), ``obstacles`` (O, 6) or (steps, O, 6) and the step
    ``h``; when ``sampling``, its noise (steps + 1, F·8), prior velocity (R, 2), delay, window
    and ticks."""
    check_data(data)
    if lead.ndim != 2 or lead.shape[1] != 6 or lead.shape[0] < 1:
        raise ValueError(f"lead must have shape (steps, 6) with steps >= 1, not {lead.shape}")
    steps = lead.shape[0]
    check_steps(h, steps)
    check_start(data, steps, pose0, desired, sampling)
    o = obstacles.shape[-2] if obstacles.ndim >= 2 else -1
    _shape("obstacles", obstacles, (max(o, 0), OBSTACLE), (steps, max(o, 0), OBSTACLE))


def check_start(
    data: FormationData,
    steps: int,
    pose0: NDArray[np.float64],
    desired: NDArray[np.float64],
    sampling: "Sampling | None" = None,
) -> None:
    """What one rollout of a batch of ``data`` over ``steps`` has of its own (see
    :func:`check_rollout`, which checks it too): its start poses, desired shapes and
    sampling."""
    f, r = data.followers, data.robots
    _shape("the start poses", pose0, (r, 3))
    _shape("desired", desired, (f, DESIRED), (steps, f, DESIRED))
    if sampling is None:
        return
    counts = (sampling.delay, sampling.window, sampling.ticks)
    if sampling.delay < 0 or sampling.window < 0 or sampling.ticks < 1:
        raise ValueError(f"delay and window must be >= 0 and ticks >= 1, not {counts}")
    _shape("noise", np.asarray(sampling.noise), (steps + 1, f * NOISE))
    _shape("prior_velocity", np.asarray(sampling.prior_velocity), (r, 2))

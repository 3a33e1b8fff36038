"""What the followers run beside their laws, as one frozen object handed to the closed loop,
the simulator and the phased rollouts."""

from collections.abc import Sequence
from dataclasses import dataclass, field, replace

from formation.control.laws.barrier import SafetyFilter
from formation.control.laws.safety import Safety
from formation.control.laws.sensing import Sensing
from formation.control.laws.switching import Switching
from formation.control.model.leader import control_ticks
from formation.control.model.obstacles import Disc, Wall
from formation.control.model.validation import positive


@dataclass(frozen=True)
class LoopSettings:
    """The ``obstacles`` (discs and walls) the followers switch around under ``switching``
    (None: they do not switch), the ``safety`` guards (None: off), the ``sensing`` model (None:
    exact, continuous measurements), the robots' ``radius`` (m; switching keeps their
    bodies clear, not only their castors) and the ``rate`` (Hz) at which every follower's
    controller runs, holding its command between ticks (None: continuous, the command
    recomputed at every RK4 stage; with sensing, at every step); every robot's safety
    ``barrier`` filter (:mod:`formation.control.laws.barrier`; on by default)."""

    obstacles: tuple[Disc | Wall, ...] = ()
    switching: Switching | None = None
    safety: Safety | None = None
    sensing: Sensing | None = None
    radius: float = 0.0
    rate: float | None = None
    barrier: SafetyFilter = field(default_factory=SafetyFilter)

    def __post_init__(self) -> None:
        object.__setattr__(self, "obstacles", tuple(self.obstacles))
        if self.rate is not None:
            positive(self.rate, "rate")

    @property
    def sampled(self) -> bool:
        """Whether the followers run as sampled-data controllers."""
        return self.sensing is not None or self.rate is not None

    def ticks(self, dt: float) -> int:
        """Steps of ``dt`` per control tick (1 without a rate)."""
        return control_ticks(self.rate, dt)

    def with_obstacles(self, more: Sequence[Disc]) -> "LoopSettings":
        """The same settings among ``more`` obstacles too (a removed robot's disc, say)."""
        return replace(self, obstacles=(*self.obstacles, *more))

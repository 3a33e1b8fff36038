"""What the followers run beside their laws, as one frozen object handed to the closed loop,
the simulator and the phased rollouts."""

from collections.abc import Sequence
from dataclasses import dataclass, replace

from formation.control.laws.safety import Safety
from formation.control.laws.sensing import Sensing
from formation.control.laws.switching import Switching
from formation.control.model.obstacles import Disc, Wall


@dataclass(frozen=True)
class LoopSettings:
    """The ``obstacles`` (discs and walls) the followers switch around under ``switching``
    (None: they do not switch), the ``safety`` guards (None: off), the ``sensing`` model (None:
    exact, continuous measurements) and the robots' ``radius`` (m; switching keeps their
    bodies clear, not only their castors)."""

    obstacles: tuple[Disc | Wall, ...] = ()
    switching: Switching | None = None
    safety: Safety | None = None
    sensing: Sensing | None = None
    radius: float = 0.0

    def __post_init__(self) -> None:
        object.__setattr__(self, "obstacles", tuple(self.obstacles))

    def with_obstacles(self, more: Sequence[Disc]) -> "LoopSettings":
        """The same settings among ``more`` obstacles too (a removed robot's disc, say)."""
        return replace(self, obstacles=(*self.obstacles, *more))

"""A formation: the lead robot, its followers with their laws and shape variables, and the
physical parameters every robot shares."""

from dataclasses import dataclass
from functools import cached_property
from typing import TYPE_CHECKING, ClassVar

from formation.control.model.graph import (
    FormationError,
    check_graph,
    formation_graph,
    leaders_first,
)
from formation.control.model.modes import Mode
from formation.control.model.obstacles import Disc

if TYPE_CHECKING:
    import networkx as nx

DEFAULT_GAINS = (2.0, 2.0)


@dataclass(frozen=True)
class LPsiLaw:
    """Hold distance ``l`` (m) and bearing ``psi`` (rad) to one leader, eq. (3)."""

    leader: str
    l: float
    psi: float
    kind: ClassVar[str] = Mode.L_PSI.label

    @property
    def leaders(self) -> tuple[str, ...]:
        return (self.leader,)

    @property
    def desired(self) -> tuple[float, float]:
        return (self.l, self.psi)


@dataclass(frozen=True)
class TrailLaw(LPsiLaw):
    """Hold distance ``l`` (m) and bearing ``psi`` (rad) to one leader, the bearing measured
    from a frame that follows the leader's heading by arc length, so that a file drives where
    its leader drove (:mod:`formation.control.laws.trail`); string-stable where l–ψ is not."""

    kind: ClassVar[str] = Mode.TRAIL.label


@dataclass(frozen=True)
class LLaw:
    """Hold distances ``l = (l1, l2)`` (m) to two leaders, eq. (7)."""

    leaders: tuple[str, str]
    l: tuple[float, float]
    kind: ClassVar[str] = Mode.L_L.label

    @property
    def desired(self) -> tuple[float, float]:
        return self.l


@dataclass(frozen=True)
class LObstacleLaw:
    """Hold distance ``l`` (m) to a leader and ``clearance`` (m) from a disc obstacle's surface."""

    leader: str
    obstacle: Disc
    l: float
    clearance: float
    kind: ClassVar[str] = Mode.L_OBSTACLE.label

    @property
    def leaders(self) -> tuple[str, ...]:
        return (self.leader,)

    @property
    def desired(self) -> tuple[float, float]:
        return (self.l, self.clearance)


Law = LPsiLaw | LLaw | LObstacleLaw


@dataclass(frozen=True)
class Follower:
    """A follower robot: its name, its law, and the law's gains ``(α1, α2)`` in 1/s."""

    name: str
    law: Law
    gains: tuple[float, float] = DEFAULT_GAINS


@dataclass(frozen=True)
class Formation:
    """The lead robot's name, the followers, and the shared castor offset ``d`` (m) and optional
    actuator limits ``v_max`` (m/s), ``w_max`` (rad/s), ``v_min`` (m/s, at most 0: how fast a
    robot may reverse; by default ``−v_max``) and the acceleration limits ``a_max`` (m/s²) and
    ``alpha_max`` (rad/s²) by which a command may change per second.

    Validated on construction: a rooted, acyclic graph of known robots, with every controlled
    distance greater than ``d``. Robots are indexed leader first, then followers as given."""

    leader: str
    followers: tuple[Follower, ...]
    d: float
    v_max: float | None = None
    w_max: float | None = None
    v_min: float | None = None
    a_max: float | None = None
    alpha_max: float | None = None

    def __post_init__(self) -> None:
        if not self.d > 0:
            raise FormationError(None, "d", f"must be positive (got {self.d})")
        for name in ("a_max", "alpha_max"):
            limit = getattr(self, name)
            if limit is not None and not 0 < limit < 1e299:
                raise FormationError(None, name, f"must be positive and finite (got {limit})")
        if self.v_min is not None and not self.v_min <= 0:
            raise FormationError(None, "v_min", f"must not be positive (got {self.v_min})")
        for f in self.followers:
            distances = f.law.l if isinstance(f.law, LLaw) else (f.law.l,)
            for value in distances:
                if not value > self.d:
                    raise FormationError(
                        f.name, "l", f"must be greater than d = {self.d} (got {value})"
                    )
            if any(not g > 0 for g in f.gains):
                raise FormationError(f.name, "gains", f"must be positive (got {list(f.gains)})")
        check_graph(self.leader, self.followers)

    @property
    def names(self) -> tuple[str, ...]:
        """Robot names, leader first."""
        return (self.leader, *(f.name for f in self.followers))

    @cached_property
    def graph(self) -> "nx.DiGraph":
        """Leader → follower edges labelled with ``law`` and ``desired`` shape variables."""
        return formation_graph(self.leader, self.followers)

    @cached_property
    def order(self) -> tuple[int, ...]:
        """Follower indices (into ``followers``) in an order where leaders come first."""
        return leaders_first(self.leader, self.followers)

    @cached_property
    def _indices(self) -> dict[str, int]:
        return {name: i for i, name in enumerate(self.names)}

    def index(self, name: str) -> int:
        """Robot index of ``name`` (0 for the leader); ValueError for an unknown name."""
        try:
            return self._indices[name]
        except KeyError:
            raise ValueError(f"{name!r} is not a robot of this formation") from None

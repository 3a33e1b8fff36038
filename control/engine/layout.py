"""A formation as data for the engine: index arrays in place of generated structure.

Robots are indexed leader first (0), then followers in the formation's order (follower ``j`` is
robot ``j + 1``). Every array is what the C driver (``driver.c``) and the VM read."""

from dataclasses import dataclass, field
from functools import cached_property

import numpy as np
from numpy.typing import NDArray

from formation.control.engine.settings import LoopSettings
from formation.control.interface.parameters import defaults
from formation.control.interface.sizes import memory_stride
from formation.control.laws.follower import Config, Kind, configs
from formation.control.laws.slots import (
    NO_COMMAND,
    NO_RAMP,
    OBSTACLE,
    Decision,
    Shared,
)
from formation.control.model.formation import Formation, LLaw, LObstacleLaw, LPsiLaw, TrailLaw
from formation.control.model.obstacles import Disc, Wall

Ints = NDArray[np.int64]
Floats = NDArray[np.float64]


def _kind(law: LPsiLaw | LLaw | LObstacleLaw) -> Kind:
    if isinstance(law, TrailLaw):
        return Kind.TRAIL
    if isinstance(law, LPsiLaw):
        return Kind.L_PSI
    return Kind.L_L if isinstance(law, LLaw) else Kind.L_OBSTACLE


def follower_configs(formation: Formation, settings: LoopSettings) -> tuple[Config, ...]:
    """Each follower's :class:`Config` under ``settings``."""
    switching = settings.switching is not None and bool(settings.obstacles)
    safety = settings.safety is not None
    found = []
    for f in formation.followers:
        kind = _kind(f.law)
        switch = switching and kind.bearing
        guard = safety and (kind == Kind.L_L or switch)
        found.append(Config(kind, switch=switch, stop=safety, guard=guard))
    return tuple(found)


def obstacle_row(obstacle: Disc | Wall) -> list[float]:
    """An obstacle as the kernels' row (:class:`~formation.control.laws.slots.Obstacle`)."""
    if isinstance(obstacle, Disc):
        return [*obstacle.center, obstacle.radius, 0.0, 0.0, 0.0]
    return [*obstacle.center, 0.0, *obstacle.half, obstacle.angle]


def obstacle_rows(
    obstacles: "tuple[Disc | Wall, ...]", dt: float, steps: int, start: float = 0.0
) -> NDArray[np.float64] | None:
    """The obstacles' rows at each step's start ``(steps, O, 6)``, from ``start`` (s), where
    a disc moves; None where none does."""
    if not any(isinstance(o, Disc) and o.moving for o in obstacles):
        return None
    t = start + np.arange(steps) * dt
    rows = np.tile(np.array([obstacle_row(o) for o in obstacles]), (steps, 1, 1))
    for i, o in enumerate(obstacles):
        if isinstance(o, Disc) and o.moving:
            rows[:, i, :2] = o.center_at(t)
    return rows


def shared_values(formation: Formation, settings: LoopSettings) -> Floats:
    """The :class:`Shared` numbers: limits, switching and safety thresholds, each its
    documented default (:func:`~formation.control.interface.parameters.defaults`) where the
    formation and the settings set none."""
    values = np.array(defaults())
    limits = {
        Shared.V_MAX: formation.v_max,
        Shared.W_MAX: formation.w_max,
        Shared.A_MAX: formation.a_max,
        Shared.ALPHA_MAX: formation.alpha_max,
    }
    for member, limit in limits.items():
        if limit is not None:
            values[member] = limit
    if formation.v_max is not None or formation.v_min is not None:
        values[Shared.V_MIN] = -values[Shared.V_MAX] if formation.v_min is None else formation.v_min
    if settings.switching is not None:
        values[Shared.ENTER] = settings.switching.distance
        values[Shared.EXIT] = settings.switching.exit_distance
        values[Shared.CLEARANCE] = settings.switching.held_clearance
        values[Shared.RAMP_RATE] = settings.switching.ramp_rate
        values[Shared.RAMP_MIN] = settings.switching.ramp_min
        values[Shared.BODY] = float(settings.switching.body)
    values[Shared.RADIUS] = settings.radius
    if settings.safety is not None:
        values[Shared.STOP_SPEED : Shared.SINGULAR_EXIT + 1] = settings.safety.values()
    return values


@dataclass(frozen=True)
class FormationData:
    """``configs`` (F,) and their ``kernel`` indices, ``order`` (F,) the followers leaders
    first, ``leaders`` (F, 2) robot indices (−1: none), ``switching`` (F,) 1 where a follower
    switches near obstacles, ``gains`` (F, 3) ``[d, α1, α2]``, ``own_obstacle`` (F, 6) an
    obstacle law's disc, ``shared`` the :class:`Shared` numbers, ``decisions`` (F,
    :attr:`memory`) at the start and the ``obstacles`` (O, 6) the followers switch around
    (discs, then walls), as :func:`obstacle_row`; the safety ``filter``'s numbers
    (:class:`~formation.control.laws.barrier.FilterParam`), the ``leader_command`` (2) the
    lead robot applied before the start (``NO_COMMAND``: none) and the ``obstacle_before``
    (O, 6) a step before the start, whence the filter measures a disc's velocity at the first
    step (empty: none, the discs taken as standing then)."""

    robots: int
    configs: tuple[Config, ...]
    kernel: Ints
    order: Ints
    leaders: Ints
    switching: Ints
    gains: Floats
    own_obstacle: Floats
    shared: Floats
    decisions: Floats
    obstacles: Floats
    filter: Floats
    leader_command: Floats
    obstacle_before: Floats = field(default_factory=lambda: np.zeros((0, OBSTACLE)))

    @property
    def followers(self) -> int:
        return len(self.configs)

    @cached_property
    def memory(self) -> int:
        """Each follower's memory slots (its row of ``decisions``): the most any of
        ``configs`` carries, as the driver lays them out."""
        return memory_stride(self.configs)


def formation_data(formation: Formation, settings: LoopSettings = LoopSettings()) -> FormationData:
    """``formation`` among ``settings`` as arrays."""
    known = configs()
    followers = formation.followers
    found = follower_configs(formation, settings)
    count = len(followers)
    leaders = np.full((count, 2), -1, dtype=np.int64)
    own = np.zeros((count, OBSTACLE))
    decisions = np.zeros((count, memory_stride(found)))
    decisions[:, Decision.APPLIED_V : Decision.APPLIED_W + 1] = NO_COMMAND
    for j, f in enumerate(followers):
        for slot, name in enumerate(f.law.leaders):
            leaders[j, slot] = formation.index(name)
        if isinstance(f.law, LObstacleLaw):
            own[j] = obstacle_row(f.law.obstacle)
        if found[j].switch:
            decisions[j, Decision.HELD] = f.law.desired[0]
            decisions[j, Decision.SINCE] = NO_RAMP
    obstacles = [obstacle_row(o) for o in settings.obstacles]
    return FormationData(
        robots=len(formation.names),
        configs=found,
        kernel=np.array([known.index(c) for c in found], dtype=np.int64),
        order=np.array(formation.order, dtype=np.int64),
        leaders=leaders,
        switching=np.array([c.switch for c in found], dtype=np.int64),
        gains=np.array([[formation.d, *f.gains] for f in followers], dtype=float).reshape(-1, 3),
        own_obstacle=own,
        shared=shared_values(formation, settings),
        decisions=decisions,
        obstacles=np.array(obstacles, dtype=float).reshape(-1, OBSTACLE),
        filter=np.array(settings.barrier.values(), dtype=float),
        leader_command=np.full(2, NO_COMMAND),
    )

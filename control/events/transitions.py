"""Graph transitions: a formation changing who follows whom (the paper's Fig. 3, G → H), for
example a triangle becoming a single file to pass a narrow gap and re-forming after it.

A transition names the followers whose laws change (the non-zero columns of the transition
matrix ``T = A_final − A_initial``) and their new laws. When it triggers (at a time, or when the
leader enters a region) the changes are ordered so that every intermediate graph is a valid
formation (one root, one or two leaders each, acyclic), every robot can sense its new leaders
(within ``sensing_range`` of its castor), and no robot comes within ``2 radius + CLEARANCE`` of
another while the changing follower ramps to its new place, its own followers moving with it
by their laws (checked on the formation's nominal geometry: every robot at its shape behind
the leader driving straight). The changes
then run one after another, ``over`` seconds each, longer where the leader's speed asks for it
(:func:`~formation.control.events.pacing.paced`): each follower switches to its new law with
the shape it has at that moment and the rate it is changing at, and ramps it to the target
along a cubic from that shape and rate to the target at rest."""

import math
from collections.abc import Sequence
from dataclasses import dataclass

import numpy as np
from numpy.typing import NDArray

from formation.control.events.ordering import current_shape, plan_order, shape_rate, with_law
from formation.control.events.pacing import mean_speed, paced_steps
from formation.control.events.phases import Event, LawChange, World
from formation.control.events.shape_change import shorter_way, smooth_step
from formation.control.model.formation import Follower, Formation, LPsiLaw
from formation.control.model.graph import FormationError
from formation.control.model.leader import LeaderMotion, drive

SHORTEST = 3.0
"""s: the shortest step of a transition that leaves its pace to the kinematics."""
WINDOW = 3.0
"""s per step: how long the leader's mean speed is taken over when the pace is not given."""


class TransitionError(Exception):
    """A transition that cannot be carried out: ``index`` of the transition and why."""

    def __init__(self, index: int, message: str) -> None:
        self.index = index
        self.message = message
        super().__init__(message)


@dataclass(frozen=True)
class Transition:
    """Change the laws of ``targets`` (followers by name, with their new laws and gains) one
    after another, ``over`` seconds each at least (None: each as fast as :func:`paced`
    allows, at least ``SHORTEST``), from ``at`` seconds or from when the leader first enters
    ``region = (x_min, y_min, x_max, y_max)``."""

    targets: tuple[Follower, ...]
    over: float | None
    at: float | None = None
    region: tuple[float, float, float, float] | None = None


def _reachable(formation: Formation, targets: Sequence[Follower]) -> list[Follower] | None:
    """An order of ``targets`` through valid formations, by the graph alone (None if none)."""
    if not targets:
        return []
    for k, follower in enumerate(targets):
        try:
            changed = with_law(formation, follower)
        except FormationError:
            continue
        rest = _reachable(changed, [*targets[:k], *targets[k + 1 :]])
        if rest is not None:
            return [follower, *rest]
    return None


def check_transition(formation: Formation, transition: Transition) -> Formation:
    """The formation after ``transition``; raises FormationError (naming the first target)
    when no order of its changes passes through valid formations only."""
    names = {f.name for f in formation.followers}
    for target in transition.targets:
        if target.name not in names:
            raise FormationError(target.name, "name", "not a follower of the formation")
    if len({t.name for t in transition.targets}) != len(transition.targets):
        raise FormationError(transition.targets[0].name, "name", "changed twice")
    order = _reachable(formation, list(transition.targets))
    if order is None:
        first = transition.targets[0].name
        raise FormationError(
            first,
            "leaders",
            "no order of the changes keeps every intermediate graph a valid formation",
        )
    final = formation
    for target in order:
        final = with_law(final, target)
    return final


def leader_path(
    motion: LeaderMotion, start: Sequence[float], dt: float, steps: int
) -> NDArray[np.float64]:
    """The lead robot's poses ``(steps + 1, 3)``, integrated as the rollout does (RK4 on the
    stage velocities)."""
    return drive(motion.stage_controls(dt, steps), start, dt)


def trigger_step(transition: Transition, path: NDArray[np.float64], dt: float) -> int | None:
    """The step a transition starts at, from the leader's ``path`` (None: never)."""
    if transition.at is not None:
        return round(transition.at / dt)
    assert transition.region is not None
    x0, y0, x1, y1 = transition.region
    inside = (path[:, 0] >= x0) & (path[:, 0] <= x1) & (path[:, 1] >= y0) & (path[:, 1] <= y1)
    hits = np.flatnonzero(inside)
    return int(hits[0]) if hits.size else None


@dataclass(frozen=True)
class Change:
    """The event of one follower switching to ``target`` at ``step``, its shape ramped over
    ``over`` steps from the value it has then."""

    step: int
    target: Follower
    over: int
    asked: int | None = None

    def apply(self, world: World) -> Sequence[Event]:
        formation = world.formation
        old = next(f for f in formation.followers if f.name == self.target.name)
        poses = {n: world.pose[world.names.index(n)] for n in formation.names}
        me = poses[self.target.name]
        start = current_shape(self.target.law, me, poses, formation.d)
        goal = shorter_way(start, self.target.law.desired, isinstance(self.target.law, LPsiLaw))
        velocities = {n: world.velocity[world.names.index(n)] for n in formation.names}
        moving = velocities[self.target.name]
        rate = shape_rate(self.target.law, me, moving, poses, velocities, formation.d)
        rate = np.where(np.isfinite(rate), rate, 0.0)
        k = np.arange(world.steps) - self.step
        s = np.clip(k / max(self.over, 1), 0.0, 1.0)[:, None]
        span = max(self.over, 1) * world.dt
        # A cubic from the shape and rate the follower has to the target at rest. The rate it
        # starts with is fed forward, so its command does not jump at the switch (a jump that
        # each follower behind it amplifies, by about l/d); the ramp to the target is not:
        # tracking it exactly brought two of corridor's robots into contact (its lag keeps them
        # apart). Shape changes feed their whole ramp forward.
        ramp = start + smooth_step(s) * (goal - start) + rate * span * s * (1 - s) ** 2
        fed = np.where(k[:, None] >= 0, rate * (1 - s) * (1 - 3 * s), 0.0)
        world.schedule[self.target.name] = np.concatenate([ramp, fed], axis=-1)
        world.formation = with_law(formation, self.target)
        world.changes.append(
            LawChange(
                self.step,
                self.step * world.dt,
                self.target.name,
                old.law.kind,
                old.law.leaders,
                self.target.law.kind,
                self.target.law.leaders,
                over=self.over * world.dt,
                asked=None if self.asked is None else self.asked * world.dt,
            )
        )
        return ()


@dataclass(frozen=True)
class Start:
    """The event of transition ``index`` triggering at ``step``: it orders its changes on the
    formation as it is then and schedules them, each over the transition's ``over`` or, when
    that is too short for the leader's ``lead_speed`` (m/s), over :func:`paced`'s."""

    step: int
    index: int
    transition: Transition
    sensing_range: float | None
    lead_speed: float = math.inf

    def apply(self, world: World) -> Sequence[Event]:
        formation = world.formation
        try:
            order = plan_order(
                formation,
                self.transition.targets,
                world.poses_of(formation),
                world.radius,
                self.sensing_range,
            )
        except FormationError as e:
            raise TransitionError(self.index, e.message) from None
        given = self.transition.over
        asked = round((SHORTEST if given is None else given) / world.dt)
        changes, step = [], self.step
        for move in order:
            over = max(asked, paced_steps(move.rate, self.lead_speed, world.dt))
            lengthened = given is not None and over > asked
            changes.append(Change(step, move.target, over, asked if lengthened else None))
            step += over
        return changes


def transition_events(
    transitions: Sequence[Transition],
    path: NDArray[np.float64],
    dt: float,
    sensing_range: float | None,
) -> list[Start]:
    """The transitions that trigger within the run, as events, for the lead robot on ``path``
    (:func:`leader_path`, ``(steps + 1, 3)``)."""
    steps = len(path) - 1
    events = []
    for i, transition in enumerate(transitions):
        step = trigger_step(transition, path, dt)
        if step is not None and step < steps:
            over = WINDOW if transition.over is None else transition.over
            speed = mean_speed(path, step, round(len(transition.targets) * over / dt), dt)
            events.append(Start(step, i, transition, sensing_range, speed))
    return events

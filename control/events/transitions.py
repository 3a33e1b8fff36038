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
then run one after another, ``over`` seconds apart: each follower switches to its new law with
the shape it has at that moment and ramps it to the target along the smooth step."""

import math
from collections.abc import Sequence
from dataclasses import dataclass, replace

import numpy as np
from formation.control.analysis.shape import distance_np, lpsi_shape_np
from formation.control.events.phases import Event, LawChange, World
from formation.control.events.shape_change import smooth_step
from formation.control.model.formation import Follower, Formation, Law, LLaw, LPsiLaw
from formation.control.model.graph import FormationError
from formation.control.model.leader import LeaderMotion
from formation.control.model.unicycle import castor_np, wrap_angle_np
from numpy.typing import NDArray

CLEARANCE = 0.1
"""Extra room (m) beyond 2 radius kept between robots on the planned moves."""
RAMP_SAMPLES = 21


class TransitionError(Exception):
    """A transition that cannot be carried out: ``index`` of the transition and why."""

    def __init__(self, index: int, message: str) -> None:
        self.index = index
        self.message = message
        super().__init__(message)


@dataclass(frozen=True)
class Transition:
    """Change the laws of ``targets`` (followers by name, with their new laws and gains) one
    after another, ``over`` seconds each, from ``at`` seconds or from when the leader first
    enters ``region = (x_min, y_min, x_max, y_max)``."""

    targets: tuple[Follower, ...]
    over: float
    at: float | None = None
    region: tuple[float, float, float, float] | None = None


def with_law(formation: Formation, follower: Follower) -> Formation:
    """``formation`` with ``follower`` (by name) replaced; raises FormationError if invalid."""
    followers = tuple(follower if f.name == follower.name else f for f in formation.followers)
    return replace(formation, followers=followers)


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


def current_shape(
    law: Law, me: NDArray[np.float64], poses: dict[str, NDArray[np.float64]], d: float
) -> NDArray[np.float64]:
    """The values of ``law``'s shape variables for a follower at ``me`` among ``poses``."""
    if isinstance(law, LPsiLaw):
        l, psi = lpsi_shape_np(me, poses[law.leader], d)
        return np.array([float(l), float(psi)])
    if isinstance(law, LLaw):
        return np.array([float(distance_np(me, poses[n], d)) for n in law.leaders])
    raise FormationError(None, "law", f"a transition cannot change to {law.kind}")


def _place(
    law: Law, shape: NDArray[np.float64], poses: dict[str, NDArray[np.float64]], side: float
) -> NDArray[np.float64]:
    """The castor position ``shape`` puts a follower at (for l–l on ``side`` of the line from
    leader 1 to leader 2, the sign of sin(γ1 − γ2))."""
    if isinstance(law, LPsiLaw):
        lead = poses[law.leader]
        bearing = lead[2] + shape[1]
        return np.asarray(lead[:2] + shape[0] * np.array([math.cos(bearing), math.sin(bearing)]))
    assert isinstance(law, LLaw)
    p1, p2 = (poses[n][:2] for n in law.leaders)
    span = max(float(np.linalg.norm(p2 - p1)), 1e-9)
    e = (p2 - p1) / span
    along = (shape[0] ** 2 - shape[1] ** 2 + span**2) / (2 * span)
    offset = math.sqrt(max(shape[0] ** 2 - along**2, 0.0))
    return np.asarray(p1 + along * e + side * offset * np.array([e[1], -e[0]]))


def side_of(
    law: Law, me: NDArray[np.float64], poses: dict[str, NDArray[np.float64]], d: float
) -> float:
    if not isinstance(law, LLaw):
        return 1.0
    c = castor_np(me, d)
    p1, p2 = (poses[n][:2] for n in law.leaders)
    u1, u2 = c - p1, c - p2
    return 1.0 if u2[0] * u1[1] - u2[1] * u1[0] >= 0 else -1.0


def nominal_poses(
    formation: Formation,
    shapes: dict[str, NDArray[np.float64]],
    lead: NDArray[np.float64],
    sides: dict[str, float],
) -> dict[str, NDArray[np.float64]]:
    """Where every robot settles with ``shapes`` behind a leader at ``lead`` driving straight:
    each castor at its law's place (l–l on its ``side``), every heading the leader's."""
    poses = {formation.leader: np.asarray(lead, dtype=float)}
    heading = np.array([math.cos(lead[2]), math.sin(lead[2])])
    for j in formation.order:
        f = formation.followers[j]
        c = _place(f.law, shapes[f.name], poses, sides.get(f.name, 1.0))
        poses[f.name] = np.array([*(c - formation.d * heading), lead[2]])
    return poses


def _closest(poses: dict[str, NDArray[np.float64]]) -> float:
    xy = np.array([p[:2] for p in poses.values()])
    i, j = np.triu_indices(len(xy), k=1)
    return float(np.linalg.norm(xy[i] - xy[j], axis=1).min()) if i.size else math.inf


def plan_order(
    formation: Formation,
    targets: Sequence[Follower],
    pose: NDArray[np.float64],
    radius: float,
    sensing_range: float | None,
) -> list[Follower]:
    """An order of the changes from robots at ``pose`` (R, 3, in ``formation.names`` order),
    checked on the formation's nominal geometry (:func:`nominal_poses`); raises
    FormationError with the reason when there is none."""
    actual = {n: pose[i] for i, n in enumerate(formation.names)}
    sides = {
        f.name: side_of(f.law, actual[f.name], actual, formation.d) for f in formation.followers
    }
    sides |= {t.name: side_of(t.law, actual[t.name], actual, formation.d) for t in targets}
    shapes = {f.name: np.asarray(f.law.desired, dtype=float) for f in formation.followers}
    lead = actual[formation.leader]
    reasons: list[str] = []

    def search(
        current: Formation, shapes: dict[str, NDArray[np.float64]], left: list[Follower]
    ) -> list[Follower] | None:
        if not left:
            return []
        places = nominal_poses(current, shapes, lead, sides)
        for k, target in enumerate(left):
            try:
                changed = with_law(current, target)
            except FormationError as e:
                reasons.append(f"{target.name}: {e.message}")
                continue
            me = castor_np(places[target.name], current.d)
            if sensing_range is not None:
                far = [
                    n
                    for n in target.law.leaders
                    if np.linalg.norm(me - places[n][:2]) > sensing_range
                ]
                if far:
                    gap = np.linalg.norm(me - places[far[0]][:2])
                    reasons.append(
                        f"{target.name} cannot sense {far[0]} ({gap:.2f} m > sensing range "
                        f"{sensing_range:g} m)"
                    )
                    continue
            moved = _move(changed, target, shapes, places, lead, sides, radius)
            if isinstance(moved, str):
                reasons.append(moved)
                continue
            rest = search(changed, moved, [*left[:k], *left[k + 1 :]])
            if rest is not None:
                return [target, *rest]
        return None

    order = search(formation, shapes, list(targets))
    if order is None:
        why = reasons[-1] if reasons else "no valid order"
        raise FormationError(targets[0].name if targets else None, "transition", why)
    return order


def _move(
    changed: Formation,
    target: Follower,
    shapes: dict[str, NDArray[np.float64]],
    places: dict[str, NDArray[np.float64]],
    lead: NDArray[np.float64],
    sides: dict[str, float],
    radius: float,
) -> dict[str, NDArray[np.float64]] | str:
    """The shapes after ``target`` ramps from where it is to its new shape, or why the ramp
    would bring two robots within ``2 radius + CLEARANCE`` of each other."""
    start = current_shape(target.law, places[target.name], places, changed.d)
    goal = np.asarray(target.law.desired, dtype=float)
    if isinstance(target.law, LPsiLaw):
        goal[1] = start[1] + float(wrap_angle_np(goal[1] - start[1]))
    closest = math.inf
    for s in np.linspace(0.0, 1.0, RAMP_SAMPLES):
        ramp = shapes | {target.name: start + s * (goal - start)}
        closest = min(closest, _closest(nominal_poses(changed, ramp, lead, sides)))
    if closest < 2 * radius + CLEARANCE:
        return f"{target.name}'s move to its new place passes {closest:.2f} m from another robot"
    return shapes | {target.name: goal}


def leader_path(
    motion: LeaderMotion, start: Sequence[float], dt: float, steps: int
) -> NDArray[np.float64]:
    """The lead robot's poses ``(steps + 1, 3)``, integrated as the rollout does (RK4 on the
    stage velocities)."""
    stages = motion.stage_controls(dt, steps)
    pose = np.empty((steps + 1, 3))
    pose[0] = start

    def rhs(x: NDArray[np.float64], u: NDArray[np.float64]) -> NDArray[np.float64]:
        return np.array([u[0] * math.cos(x[2]), u[0] * math.sin(x[2]), u[1]])

    for k in range(steps):
        x, (u0, um, u1) = pose[k], stages[k]
        k1 = rhs(x, u0)
        k2 = rhs(x + dt / 2 * k1, um)
        k3 = rhs(x + dt / 2 * k2, um)
        k4 = rhs(x + dt * k3, u1)
        pose[k + 1] = x + dt / 6 * (k1 + 2 * k2 + 2 * k3 + k4)
    return pose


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

    def apply(self, world: World) -> Sequence[Event]:
        formation = world.formation
        old = next(f for f in formation.followers if f.name == self.target.name)
        poses = {n: world.pose[world.names.index(n)] for n in formation.names}
        me = poses[self.target.name]
        start = current_shape(self.target.law, me, poses, formation.d)
        goal = np.asarray(self.target.law.desired, dtype=float)
        if isinstance(self.target.law, LPsiLaw):
            goal[1] = start[1] + float(wrap_angle_np(goal[1] - start[1]))
        s = np.clip((np.arange(world.steps) - self.step) / max(self.over, 1), 0.0, 1.0)
        blend = smooth_step(s)[:, None]
        # The ramp's rate is not fed forward here: tracking a transition's ramp exactly brought
        # two of corridor's robots into contact (its lag keeps them apart); shape changes do.
        ramp = start + blend * (goal - start)
        world.schedule[self.target.name] = np.concatenate([ramp, np.zeros_like(ramp)], axis=-1)
        world.formation = with_law(formation, self.target)
        world.changes.append(
            LawChange(
                self.step * world.dt,
                self.target.name,
                old.law.kind,
                old.law.leaders,
                self.target.law.kind,
                self.target.law.leaders,
            )
        )
        return ()


@dataclass(frozen=True)
class Start:
    """The event of transition ``index`` triggering at ``step``: it orders its changes on the
    formation as it is then and schedules them."""

    step: int
    index: int
    transition: Transition
    sensing_range: float | None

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
        over = round(self.transition.over / world.dt)
        return [Change(self.step + k * over, t, over) for k, t in enumerate(order)]


def transition_events(
    transitions: Sequence[Transition],
    motion: LeaderMotion,
    start: Sequence[float],
    dt: float,
    steps: int,
    sensing_range: float | None,
) -> list[Start]:
    """The transitions that trigger within the run, as events."""
    if not transitions:
        return []
    path = leader_path(motion, start, dt, steps)
    events = []
    for i, transition in enumerate(transitions):
        step = trigger_step(transition, path, dt)
        if step is not None and step < steps:
            events.append(Start(step, i, transition, sensing_range))
    return events

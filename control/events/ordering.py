"""Ordering a transition's changes on the formation's nominal geometry: every robot at its
shape behind the leader driving straight. A change is accepted only if the graph after it is a
valid formation, the follower can sense its new leaders, and no two robots come within
``2 radius + CLEARANCE`` of each other while it ramps from where it is to its new shape, its
own followers moving by their laws. Each accepted change also says how fast the ramp moves the
robots' nominal places (:class:`Move`), from which the transition paces it."""

import math
from collections.abc import Sequence
from dataclasses import dataclass, replace

import numpy as np
from numpy.typing import NDArray

from formation.control.analysis.shape import distance_np, lpsi_shape_np
from formation.control.events.shape_change import shorter_way
from formation.control.model.formation import Follower, Formation, Law, LLaw, LPsiLaw
from formation.control.model.graph import FormationError
from formation.control.model.unicycle import castor_np

CLEARANCE = 0.1
"""Extra room (m) beyond 2 radius kept between robots on the planned moves."""
RAMP_SAMPLES = 21


@dataclass(frozen=True)
class Move:
    """One change of an ordered transition: ``target`` (the follower with its new law) and
    ``rate``, the fastest any robot's nominal place moves along the ramp, in metres per unit
    of ramp (its speed is ``rate`` times the ramp parameter's rate)."""

    target: Follower
    rate: float


def with_law(formation: Formation, follower: Follower) -> Formation:
    """``formation`` with ``follower`` (by name) replaced; raises FormationError if invalid."""
    followers = tuple(follower if f.name == follower.name else f for f in formation.followers)
    return replace(formation, followers=followers)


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


def shape_rate(
    law: Law,
    me: NDArray[np.float64],
    command: NDArray[np.float64],
    poses: dict[str, NDArray[np.float64]],
    velocities: dict[str, NDArray[np.float64]],
    d: float,
) -> NDArray[np.float64]:
    """The rates of ``law``'s shape variables (``[l̇, ψ̇]`` or ``[l̇1, l̇2]``) for a follower
    at ``me`` driving ``command = [v, ω]``, its leaders at ``poses`` driving ``velocities``."""
    heading = np.array([math.cos(me[2]), math.sin(me[2])])
    across = np.array([-heading[1], heading[0]])
    moving = command[0] * heading + d * command[1] * across
    here = castor_np(me, d)
    rates = []
    for name in law.leaders:
        lead, (v, w) = poses[name], velocities[name]
        r = here - lead[:2]
        relative = moving - v * np.array([math.cos(lead[2]), math.sin(lead[2])])
        length2 = max(float(r @ r), 1e-18)
        rates.append(float(r @ relative) / math.sqrt(length2))
        if isinstance(law, LPsiLaw):
            rates.append(float(r[0] * relative[1] - r[1] * relative[0]) / length2 - w)
    return np.array(rates)


def _castor_place(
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
    """The side (±1) of the line from an l–l follower's first leader to its second that it is
    on (1 for any other law)."""
    if not isinstance(law, LLaw):
        return 1.0
    c = castor_np(me, d)
    p1, p2 = (poses[n][:2] for n in law.leaders)
    u1, u2 = c - p1, c - p2
    return 1.0 if u2[0] * u1[1] - u2[1] * u1[0] >= 0 else -1.0


def sides_of(formation: Formation, actual: dict[str, NDArray[np.float64]]) -> dict[str, float]:
    """:func:`side_of` of every follower of ``formation`` at its ``actual`` pose."""
    return {
        f.name: side_of(f.law, actual[f.name], actual, formation.d) for f in formation.followers
    }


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
        c = _castor_place(f.law, shapes[f.name], poses, sides.get(f.name, 1.0))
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
) -> list[Move]:
    """An order of the changes from robots at ``pose`` (R, 3, in ``formation.names`` order),
    checked on the formation's nominal geometry (:func:`nominal_poses`); raises
    FormationError with the reason when there is none."""
    actual = {n: pose[i] for i, n in enumerate(formation.names)}
    sides = sides_of(formation, actual)
    sides |= {t.name: side_of(t.law, actual[t.name], actual, formation.d) for t in targets}
    shapes = {f.name: np.asarray(f.law.desired, dtype=float) for f in formation.followers}
    lead = actual[formation.leader]
    reasons: list[str] = []

    def search(
        current: Formation, shapes: dict[str, NDArray[np.float64]], left: list[Follower]
    ) -> list[Move] | None:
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
            rest = search(changed, moved[0], [*left[:k], *left[k + 1 :]])
            if rest is not None:
                return [Move(target, moved[1]), *rest]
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
) -> tuple[dict[str, NDArray[np.float64]], float] | str:
    """The shapes after ``target`` ramps from where it is to its new shape and the ramp's
    :attr:`Move.rate`, or why the ramp would bring two robots within ``2 radius + CLEARANCE``
    of each other."""
    start = current_shape(target.law, places[target.name], places, changed.d)
    goal = shorter_way(start, target.law.desired, isinstance(target.law, LPsiLaw))
    ramp = ramp_poses(changed, shapes | {target.name: start}, target.name, goal, sides, lead)
    closest = min(_closest(poses) for poses in ramp)
    if closest < 2 * radius + CLEARANCE:
        return f"{target.name}'s move to its new place passes {closest:.2f} m from another robot"
    return shapes | {target.name: goal}, place_rate(changed, ramp)


def ramp_poses(
    formation: Formation,
    shapes: dict[str, NDArray[np.float64]],
    robot: str,
    goal: NDArray[np.float64],
    sides: dict[str, float],
    lead: NDArray[np.float64] | None = None,
) -> list[dict[str, NDArray[np.float64]]]:
    """The nominal poses (:func:`nominal_poses`, behind a leader at ``lead``, the origin by
    default) at ``RAMP_SAMPLES`` points while ``robot``'s shape ramps from ``shapes[robot]``
    to ``goal``, the other shapes held."""
    start = shapes[robot]
    at = np.zeros(3) if lead is None else lead
    return [
        nominal_poses(formation, shapes | {robot: start + s * (goal - start)}, at, sides)
        for s in np.linspace(0.0, 1.0, RAMP_SAMPLES)
    ]


def place_rate(formation: Formation, ramp: list[dict[str, NDArray[np.float64]]]) -> float:
    """The fastest any robot's nominal place moves along ``ramp`` (:func:`ramp_poses`), in
    metres per unit of ramp."""
    xy = np.array([[poses[n][:2] for n in formation.names] for poses in ramp])
    return float(np.linalg.norm(np.diff(xy, axis=0), axis=-1).max() * (len(ramp) - 1))

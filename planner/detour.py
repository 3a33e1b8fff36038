"""A lower bound on the cost of passing a disc on its other side, so that a probe of that side
(:mod:`.passing`) is solved only where its plan could be kept.

In the frame of a disc of constant velocity ``u`` the leader's path ``r(t) = q(t) − c(t)`` runs
from ``a = start − c(0)`` to ``b = goal − c(T)`` outside the grown radius ``ρ``, sweeping an
angle ``φ`` round the centre; the paths round the other side sweep ``φ ∓ 2π``. The shortest
path sweeping ``|φ|`` is the chord where that is clear of the disc, else tangent, arc, tangent,
of length ``L(|φ|)``, growing with ``|φ|``. Since ``q̇ = ṙ + u`` and ``∫ ṙ dt = b − a``,
``∫ |q̇|² dt = ∫ |ṙ|² dt + 2 u·(b − a) + |u|² T ≥ L² / T + 2 u·(b − a) + |u|² T`` (Cauchy–
Schwarz). The velocity cost is at least ``∫ |q̇|² dt`` of the planned path exactly: it sums
``v²`` at the collocation points with the quadrature's weights, where ``|q̇| = |v|``, and the
quadrature is exact for ``|q̇|²`` (degree ``2d − 2``). A plan is checked clear of the disc at
every time (:func:`~.clearance.point_distance`), so every plan on the other side obeys the
bound."""

import math

import numpy as np

from formation.control.model.obstacles import Disc
from formation.planner.problem import PlanningProblem
from formation.planner.result import PlanResult

SLACK_M = 1e-6
"""m: the radius the bound takes off the grown one (a plan is clear to 1e-7 m)."""


def shortest(a: np.ndarray, b: np.ndarray, radius: float, sweep: float) -> float:
    """The length of the shortest path from ``a`` to ``b`` (m, from a disc's centre, outside
    ``radius``) that sweeps the angle ``|sweep|`` (rad) round the centre."""
    ra, rb = float(np.hypot(*a)), float(np.hypot(*b))
    turn = abs(sweep)
    seen = math.acos(min(radius / ra, 1.0)) + math.acos(min(radius / rb, 1.0))
    if turn <= seen:  # the chord keeps clear
        return math.sqrt(max(ra**2 + rb**2 - 2 * ra * rb * math.cos(turn), 0.0))
    tangents = math.sqrt(max(ra**2 - radius**2, 0.0)) + math.sqrt(max(rb**2 - radius**2, 0.0))
    return tangents + radius * (turn - seen)


def swept(plan: PlanResult, disc: Disc, radius: float) -> float:
    """The angle (rad) ``plan``'s path sweeps round ``disc``'s centre over its horizon. Its
    samples are close enough that the path moves about a quarter of ``radius`` between two,
    relative to the disc: a path outside the radius sweeping half a turn travels 2 radii."""
    extent = plan.command_range
    planned = plan.velocity_at(plan.t)[:, 0] if extent is None else extent[0]
    speed = float(np.max(np.abs(planned))) + math.hypot(*disc.velocity)
    count = math.ceil(4.0 * speed * plan.duration / radius) + 2
    t = np.linspace(0.0, plan.duration, count)
    off = plan.pose_at(t)[:, :2] - disc.center_at(t)
    angles = np.unwrap(np.arctan2(off[:, 1], off[:, 0]))
    return float(angles[-1] - angles[0])


def other_side_cost(plan: PlanResult, problem: PlanningProblem, index: int) -> float:
    """A lower bound on the cost of every plan of ``problem`` that passes disc ``index`` on
    the other side than ``plan`` does (0 where none is known: the effort cost, a free final
    time, a disc on a path)."""
    disc = problem.obstacles[index]
    if problem.cost != "velocity" or problem.free_time or disc.path:
        return 0.0
    radius = problem.grown_radius(disc) - SLACK_M
    period = problem.duration
    a = np.asarray(problem.start[:2], float) - disc.center_at(0.0)
    b = np.asarray(problem.goal[:2], float) - disc.center_at(period)
    if min(np.hypot(*a), np.hypot(*b)) <= radius:
        return 0.0
    sweep = swept(plan, disc, radius)
    length = shortest(a, b, radius, 2 * math.pi - abs(sweep))
    u = np.asarray(disc.velocity, float)
    return max(length**2 / period + 2 * float(u @ (b - a)) + float(u @ u) * period, 0.0)

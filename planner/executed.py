"""The motion the robot drives from a plan, and a certificate of its clearance and velocities.

The robot is commanded the plan's inputs, not its state polynomials: a collocation solution
satisfies the dynamics only at its points, so the motion those inputs drive leaves the
polynomials between them (by centimetres on a coarse mesh). The executed motion is integrated
here with a rigorous bound on its error, so that its clearance is certified, not sampled:

- the velocity cost commands ``[v, ω]``, polynomials per interval; the effort cost commands the
  accelerations, which integrate exactly (polynomials again) to the executed ``[v, ω]``,
  continued from the start across the intervals, not taken from the plan's velocity states;
- the heading θ(t) = θ₀ + ∫ω is the integral of a polynomial: exact;
- the position p(t) = p₀ + ∫ v (cos θ, sin θ) is integrated by the composite midpoint rule on
  steps of ``step`` s, whose error on a step of length Δt is at most √2 Δt³/24 · max|f''|
  for f = v e^{iθ} (|f''| ≤ |v''| + 2|v'||ω| + |v||ω'| + |v|ω²); the polynomials' magnitudes are
  bounded by the sums of their coefficients' magnitudes on [0, 1], and the errors add up along
  the motion (Davis & Rabinowitz, *Methods of Numerical Integration*, 2nd ed., 1984, §2.2);
- between two steps the robot moves at most max|v| · Δt/2 from the nearer one and a disc at
  most its speed times as much; distances to discs and walls are 1-Lipschitz, so the least
  gap over a step is at least the smaller gap at its ends, less their error bounds and that
  movement.

The certified clearance is therefore never above the executed motion's true least gap, and
below it by at most the error bound plus (max|v| + disc speed) Δt/2 (0.25 mm at 1 m/s for the
default step of 0.5 ms). The executed commands' extrema are those of their polynomials, exact
(:mod:`.limits`).

A lead robot with a control rate does not drive those polynomials: it holds a command per
tick (:mod:`formation.control.laws.tracking`). Held commands drive arcs, integrated here in
closed form (:func:`held_motion`, the error only the rounding), and their clearance is
certified the same way (:func:`certified_clearance`), from each disc's true motion, walking
or not (its centre moves at most at its largest speed)."""

import math
from dataclasses import dataclass

import numpy as np
from numpy.typing import ArrayLike, NDArray

from formation.control.model.leader import arcs
from formation.planner.clearance import monomials
from formation.planner.limits import command_polynomials, polynomial_range
from formation.planner.problem import PlanningProblem
from formation.planner.result import PlanResult

STEP_S = 5e-4
"""The integration step (s) of the executed motion."""

DEVIATION_M = 1e-6
"""How far (m) a rolled-out leader may be from the held commands' motion (the integrator's
error, µm-scale at most) for that motion's certificate to be its own."""

ROUNDING_M = 1e-12
"""A bound (m) on the floating-point error each step adds to the position."""


@dataclass(frozen=True)
class ExecutedMotion:
    """The driven motion on a grid ``t`` (M+1,): ``pose`` (M+1, 3), ``error`` (M+1,) the bound
    (m) on how far each position may be from the true one, ``speed`` (M,) a bound on |v| over
    each step, and the executed commands' exact ``command_range``
    ``[[v_lo, v_hi], [ω_lo, ω_hi]]``."""

    t: NDArray[np.float64]
    pose: NDArray[np.float64]
    error: NDArray[np.float64]
    speed: NDArray[np.float64]
    command_range: NDArray[np.float64]


def _integral(poly: NDArray[np.float64], start: float, h: float) -> NDArray[np.float64]:
    """Coefficients (N, m + 1) of x(τ) on each interval, x' = poly / h-scaled: x(0) = start,
    each interval starting where the last ended."""
    prim = np.stack([np.polyint(row) for row in poly]) * h  # zero at τ = 0
    ends = np.concatenate([[start], start + np.cumsum(prim.sum(axis=1))])
    prim[:, -1] += ends[:-1]
    return np.asarray(prim, dtype=float)


def _bound(poly: NDArray[np.float64]) -> NDArray[np.float64]:
    """Per row, a bound on |poly(τ)| over τ ∈ [0, 1]."""
    return np.asarray(np.abs(poly).sum(axis=1), dtype=float)


def _derivative(poly: NDArray[np.float64]) -> NDArray[np.float64]:
    m = poly.shape[1]
    if m == 1:
        return np.zeros_like(poly)
    return np.asarray(poly[:, :-1] * np.arange(m - 1, 0, -1), dtype=float)


def executed_commands(result: PlanResult) -> NDArray[np.float64]:
    """Coefficients ``(N, m, 2)`` in τ of the ``[v, ω]`` the robot drives on each interval."""
    if result.model.states == 3:
        return command_polynomials(result)
    h = result.duration / result.intervals
    accel = monomials(result.tau[1:], result.input_nodes)  # the accelerations
    start = result.state_nodes[0, 0, 3:5]
    return np.stack([_integral(accel[..., k], float(start[k]), h) for k in range(2)], axis=-1)


def executed_motion(result: PlanResult, step: float = STEP_S) -> ExecutedMotion:
    """The motion ``result``'s commands drive from its start, and its error bounds."""
    n, h = result.intervals, result.duration / result.intervals
    commands = executed_commands(result)
    v, w = commands[..., 0], commands[..., 1]
    x0 = result.state_nodes[0, 0, :3]
    theta = _integral(w, float(x0[2]), h)
    per = max(1, math.ceil(h / step))
    dt = h / per
    local = (np.arange(per) + 0.5) / per  # midpoints in τ
    powers_v = np.vander(local, v.shape[1])  # (per, m)
    powers_t = np.vander(local, theta.shape[1])
    v_mid = (v @ powers_v.T).ravel()  # (N·per,)
    theta_mid = (theta @ powers_t.T).ravel()
    moves = dt * v_mid[:, None] * np.stack([np.cos(theta_mid), np.sin(theta_mid)], axis=-1)
    position = x0[:2] + np.concatenate([np.zeros((1, 2)), np.cumsum(moves, axis=0)])
    grid = (np.arange(n)[:, None] + np.arange(per)[None, :] / per).ravel()
    theta_nodes = (theta @ np.vander(np.arange(per) / per, theta.shape[1]).T).ravel()
    heading = np.concatenate([theta_nodes, [theta[-1].sum()]])
    t = np.concatenate([grid * h, [result.duration]])
    # |f''| per interval, in time units (d/dt = (1/h) d/dτ).
    dv, ddv, dw = _derivative(v), _derivative(_derivative(v)), _derivative(w)
    bv, bw = _bound(v), _bound(w)
    second = _bound(ddv) / h**2 + 2 * _bound(dv) / h * bw + bv * _bound(dw) / h + bv * bw**2
    # Each of x and y errs by at most Δt³/24 max|f''|: the vector by √2 times that.
    per_step = np.repeat(math.sqrt(2) * dt**3 / 24 * second + ROUNDING_M, per)
    error = np.concatenate([[0.0], np.cumsum(per_step)])
    extent = polynomial_range(commands)
    return ExecutedMotion(
        t=t,
        pose=np.column_stack([position, heading]),
        error=error,
        speed=np.repeat(bv, per),
        command_range=np.stack([extent[..., 0].min(axis=0), extent[..., 1].max(axis=0)], -1),
    )


def held_motion(
    start: ArrayLike, commands: ArrayLike, tick: float, step: float = STEP_S
) -> ExecutedMotion:
    """The motion from ``start`` of ``commands`` ``(K, 2)`` ``[v, ω]``, each held ``tick`` s
    in turn, as a controller at ``1/tick`` Hz drives: arcs, integrated in closed form, on a
    grid of at most ``step`` s (the error bounds only the rounding)."""
    u = np.asarray(commands, dtype=float).reshape(-1, 2)
    x0 = np.asarray(start, dtype=float)
    per = max(1, math.ceil(tick / step))
    s = np.arange(per + 1) / per * tick  # times within a tick, its end last
    headings = x0[2] + np.concatenate([[0.0], np.cumsum(u[:, 1] * tick)])
    origin = np.column_stack([np.zeros((len(u), 2)), headings[:-1]])
    moved = arcs(origin, u, s)  # (K, per + 1, 3): each tick's arc from its own corner
    corners = x0[:2] + np.concatenate([np.zeros((1, 2)), np.cumsum(moved[:, -1, :2], axis=0)])
    xy = corners[:-1, None] + moved[:, :-1, :2]
    theta = moved[..., 2]
    count = len(u)
    position = np.concatenate([xy.reshape(-1, 2), corners[-1:]])
    heading = np.concatenate([theta[:, :-1].ravel(), headings[-1:]])
    t = np.concatenate([(np.arange(count)[:, None] * tick + s[None, :-1]).ravel(), [count * tick]])
    error = ROUNDING_M * (np.arange(len(t)) + 1.0)
    extent = np.array([[u[:, 0].min(), u[:, 0].max()], [u[:, 1].min(), u[:, 1].max()]])
    return ExecutedMotion(
        t=t,
        pose=np.column_stack([position, heading]),
        error=error,
        speed=np.repeat(np.abs(u[:, 0]), per),
        command_range=extent,
    )


def certified_clearance(motion: ExecutedMotion, problem: PlanningProblem) -> float | None:
    """A certified lower bound (m) on the least gap between ``motion`` (from the problem's
    time 0) and the grown discs and walls; None without obstacles."""
    if not problem.obstacles and not problem.walls:
        return None
    xy, t = motion.pose[:, :2], motion.t
    dt = np.diff(t)
    worst = math.inf
    sure = []
    drifts = []
    for disc in problem.obstacles:
        sure.append(np.linalg.norm(xy - disc.center_at(t), axis=1) - problem.grown_radius(disc))
        drifts.append(disc.speed)
    for wall in problem.walls:
        sure.append(wall.distance(xy) - problem.wall_clearance)
        drifts.append(0.0)
    for gap, drift in zip(sure, drifts, strict=True):
        certain = gap - motion.error
        ends = np.minimum(certain[:-1], certain[1:])
        worst = min(worst, float(np.min(ends - (motion.speed + drift) * dt / 2)))
    return worst


def executed_clearance(
    result: PlanResult, problem: PlanningProblem, step: float = STEP_S
) -> float | None:
    """A certified lower bound (m) on the least gap between the motion ``result``'s commands
    drive and the grown discs and walls (the plan's ``clearance`` is the polynomial's); None
    without obstacles."""
    if not problem.obstacles and not problem.walls:
        return None
    return certified_clearance(executed_motion(result, step), problem)

"""The leader's velocity limits over whole intervals, not only at collocation points. On each
interval ``[v, ω]`` is a polynomial in the local time τ ∈ [0, 1] (the inputs through the
collocation points of the kinematic model, the velocity states through all of its points for
the dynamic one), so its extrema are exact: at an end or at a real root of its derivative, as
for the clearance (:mod:`.clearance`). A plan whose polynomial leaves a bound is solved again
with that interval's nodes' bounds tightened by the excess, until it holds."""

import numpy as np
from numpy.typing import NDArray

from formation.planner.clearance import ROOT_TOL, least_on_interval, monomials
from formation.planner.problem import PlanningProblem
from formation.planner.result import PlanResult
from formation.planner.transcription import Transcription

LIMIT_TOL = 1e-6
"""m/s and rad/s: how far the planned command may pass a bound (Ipopt keeps bounds to about
1e-8, relaxed by its ``bound_relax_factor``)."""


def command_polynomials(result: PlanResult) -> NDArray[np.float64]:
    """Coefficients ``(N, m, 2)`` of ``[v, ω]`` per interval, highest power first."""
    if result.model.states == 3:
        return monomials(result.tau[1:], result.input_nodes)
    return monomials(result.tau, result.state_nodes[..., 3:5])


def command_range(result: PlanResult) -> NDArray[np.float64]:
    """The planned command's exact least and greatest ``[[v_lo, v_hi], [ω_lo, ω_hi]]`` over
    each interval ``(N, 2, 2)``."""
    return polynomial_range(command_polynomials(result))


def polynomial_range(poly: NDArray[np.float64]) -> NDArray[np.float64]:
    """The exact least and greatest values over τ ∈ [0, 1] of ``[v, ω]`` polynomials
    ``(N, m, 2)``, per interval ``(N, 2, 2)``."""
    if poly.shape[1] == 3:
        return _quadratic_range(poly)
    n = poly.shape[0]
    rows = np.concatenate([poly[..., 0], poly[..., 1], -poly[..., 0], -poly[..., 1]])
    least = least_on_interval(rows).reshape(4, n)  # one batch of roots for all four
    low = np.stack([least[0], least[1]], axis=-1)
    high = np.stack([-least[2], -least[3]], axis=-1)
    return np.stack([low, high], axis=-1)


def _quadratic_range(poly: NDArray[np.float64]) -> NDArray[np.float64]:
    """:func:`polynomial_range` of quadratics ``(N, 3, 2)``: the values at the ends and at
    the stationary point in [0, 1] found once for the least and the greatest (each of
    :func:`~.clearance.least_on_interval`'s operations on a negated polynomial gives the
    negated value, so these are its results bit for bit, in half its operations)."""
    a, b, c = poly[:, 0], poly[:, 1], poly[:, 2]
    two_a = 2.0 * a
    full = np.abs(two_a) > 1e-300
    tau = -b / np.where(full, two_a, 1.0)
    keep = (tau >= -ROOT_TOL) & (tau <= 1 + ROOT_TOL) & full
    tau = np.minimum(np.maximum(tau, 0.0), 1.0)
    inner = (a * tau + b) * tau + c
    at_one = a + b + c  # the row's sum, in its order
    out = np.empty((len(poly), 2, 2))
    low, high = out[..., 0], out[..., 1]
    np.minimum(at_one, c, out=low)
    np.minimum(low, inner, out=low, where=keep)
    np.maximum(at_one, c, out=high)
    np.maximum(high, inner, out=high, where=keep)
    return out


def limit_excess(
    result: PlanResult, problem: PlanningProblem, extent: NDArray[np.float64] | None = None
) -> NDArray[np.float64]:
    """How far each interval's command passes each bound ``(N, 2, 2)``: ``[..., 0]`` below
    the lower, ``[..., 1]`` above the upper (≤ 0: within); ``extent``: the result's
    :func:`command_range`, if already found."""
    extent = command_range(result) if extent is None else extent
    v_hi = np.inf if problem.v_max is None else problem.v_max
    w_hi = np.inf if problem.w_max is None else problem.w_max
    excess = np.empty(extent.shape)
    np.subtract((problem.v_min, -w_hi), extent[..., 0], out=excess[..., 0])
    np.subtract(extent[..., 1], (v_hi, w_hi), out=excess[..., 1])
    return excess


def tighten(
    lbx: NDArray[np.float64],
    ubx: NDArray[np.float64],
    lbg: NDArray[np.float64],
    ubg: NDArray[np.float64],
    transcription: Transcription,
    excess: NDArray[np.float64],
) -> None:
    """Move the bounds of each interval whose command passes a bound inwards by 1.5 times the
    excess (never past the other bound): of its inputs (kinematic model), or of the velocity
    state at its nodes and, by their constraint rows, at its points (dynamic model)."""
    tr = transcription
    for k, component, side in zip(*np.nonzero(excess > LIMIT_TOL), strict=True):
        step = 1.5 * excess[k, component, side] + LIMIT_TOL
        if tr.structure.model.states == 3:
            pairs = [(lbx, ubx, tr.input_index[k, :, component])]
        else:
            rows = tr.bound_rows[k, :, component]
            pairs = [(lbx, ubx, tr.node_index[k : k + 2, 3 + component]), (lbg, ubg, rows)]
        for lower, upper, index in pairs:
            if side == 0:
                lower[index] = np.minimum(lower[index] + step, upper[index])
            else:
                upper[index] = np.maximum(upper[index] - step, lower[index])

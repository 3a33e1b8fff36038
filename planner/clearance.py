"""The exact clearance of a planned path. On each interval the path's x(τ), y(τ) are polynomials
of the collocation degree in the local time τ ∈ [0, 1], so its squared distance to a point is a
polynomial too: its minimum over [0, 1] is at an end or at a real root of its derivative. The
distance to a wall's edge is the smallest of the distances to its two corners and, where the
path's projection falls on the edge, the distance to the edge's line (a polynomial again)."""

import functools
import math
from typing import Any

import numpy as np
from numpy.typing import NDArray

from formation.control.model.obstacles import Wall
from formation.planner.polynomials import counting

ROOT_TOL = 1e-9


def monomials(tau: NDArray[np.float64], nodes: NDArray[np.float64]) -> NDArray[np.float64]:
    """Coefficients ``(N, d+1, 2)``, highest power first, of the polynomials through ``nodes``
    ``(N, d+1, 2)`` at the points ``tau`` (d+1,)."""
    key = np.ascontiguousarray(tau, dtype=float).tobytes()
    coefficients = np.einsum("ij,njx->nix", _inverse_vander(key), nodes)
    return np.asarray(coefficients, dtype=float)


@functools.cache
def _inverse_vander(tau: bytes) -> NDArray[np.float64]:
    """The inverse of the Vandermonde matrix of the points ``tau`` (float64 bytes)."""
    x = np.frombuffer(tau, dtype=float)
    return np.asarray(np.linalg.inv(np.vander(x, x.size)))


def _squares(rows: NDArray[np.float64]) -> NDArray[np.float64]:
    """Coefficients ``(N, 2m − 1)`` of the squares of the polynomials ``rows`` (N, m)."""
    m = rows.shape[1]
    products = (rows[:, :, None] * rows[:, None, :]).reshape(len(rows), m * m)
    return np.asarray(products @ _diagonals(m))


@functools.cache
def _diagonals(m: int) -> NDArray[np.float64]:
    """``(m², 2m − 1)``: which power each product of two of ``m`` coefficients adds to."""
    out = np.zeros((m * m, 2 * m - 1))
    for i in range(m):
        for j in range(m):
            out[i * m + j, i + j] = 1.0
    return out


def least_on_interval(poly: NDArray[np.float64]) -> NDArray[np.float64]:
    """Per row of ``poly`` (N, m), highest power first, its least value on [0, 1]: at an end
    or at a real root of its derivative (all rows' roots at once, :func:`_unit_roots`)."""
    m = poly.shape[1]
    least: NDArray[np.float64] = np.minimum(poly.sum(axis=1), poly[:, -1])  # τ = 1 and 0
    if m < 3:
        return least
    if m == 3:  # a quadratic: its one stationary point in closed form
        return np.minimum(least, _quadratic_least(poly))
    tau = _unit_roots(poly[:, :-1] * np.arange(m - 1, 0, -1))  # where the slope is 0
    missing = np.isnan(tau)
    values = np.where(missing, np.inf, _horner(poly, np.where(missing, 0.0, tau)))
    lowest: NDArray[np.float64] = np.minimum(least, values.min(axis=1))
    return lowest


def _quadratic_least(poly: NDArray[np.float64]) -> NDArray[np.float64]:
    """Per row ``(a, b, c)`` of ``poly`` its value at its stationary point ``−b / 2a`` where
    that is in [0, 1] (within :data:`ROOT_TOL`, clipped to it), else inf: what the roots of the
    general case give."""
    a, b, c = poly[:, 0], poly[:, 1], poly[:, 2]
    full = np.abs(2.0 * a) > 1e-300
    tau = -b / np.where(full, 2.0 * a, 1.0)
    keep = full & (tau >= -ROOT_TOL) & (tau <= 1 + ROOT_TOL)
    tau = np.clip(tau, 0.0, 1.0)
    return np.where(keep, (a * tau + b) * tau + c, np.inf)


def point_distance(
    coefficients: NDArray[np.float64],
    point: NDArray[np.float64],
    velocity: NDArray[np.float64] | None = None,
    h: float = 0.0,
) -> float:
    """The least distance from the path (all intervals) to ``point``, or to a point moving at
    ``velocity`` from ``point`` at t = 0 (the intervals ``h`` s long): its relative position is
    still a polynomial in τ, the motion adding to its constant and linear terms."""
    drift = np.zeros(2) if velocity is None else np.asarray(velocity, dtype=float)
    start = counting(len(coefficients)) * h
    dx = np.array(coefficients[..., 0], dtype=float)
    dy = np.array(coefficients[..., 1], dtype=float)
    dx[:, -1] -= point[0] + drift[0] * start
    dy[:, -1] -= point[1] + drift[1] * start
    if dx.shape[1] > 1:
        dx[:, -2] -= drift[0] * h
        dy[:, -2] -= drift[1] * h
    squared = _squares(dx) + _squares(dy)
    best = float(np.minimum(squared.sum(axis=1), squared[:, -1]).min())  # at τ = 1 and 0
    # An interval whose least Bernstein coefficient is above that cannot come nearer, nor
    # one whose least is an end's: its polynomial keeps above that end's value.
    bernstein = _bernstein(squared)
    if bernstein.shape[1] < 3:
        return float(np.sqrt(max(best, 0.0)))
    inner = bernstein[:, 1:-1].min(axis=1)
    ends = np.minimum(bernstein[:, 0], bernstein[:, -1])
    near = (inner <= best + 1e-9 * (1.0 + abs(best))) & (inner < ends)
    if near.any():
        best = min(best, float(least_on_interval(squared[near]).min()))
    return float(np.sqrt(max(best, 0.0)))


def _bernstein(poly: NDArray[np.float64]) -> NDArray[np.float64]:
    """The Bernstein coefficients on [0, 1] of the rows of ``poly`` (N, m), highest power
    first: each polynomial lies within their range there."""
    coefficients: NDArray[np.float64] = poly @ _to_bernstein(poly.shape[1] - 1)
    return coefficients


@functools.cache
def _to_bernstein(n: int) -> NDArray[np.float64]:
    """``(n+1, n+1)``: a degree-``n`` polynomial's coefficients, highest power first, to its
    Bernstein coefficients on [0, 1]."""
    change = np.array(
        [[math.comb(k, i) / math.comb(n, i) if i <= k else 0.0 for i in range(n + 1)]
         for k in range(n + 1)]
    )  # fmt: skip
    return np.asarray(change.T[::-1])


def _unit_roots(polys: NDArray[np.float64]) -> NDArray[np.float64]:
    """The real roots in [0, 1] of each row of ``polys`` (N, k), highest power first, NaN in
    the other places ``(N, k − 1)``: all rows at once, as the eigenvalues of their companion
    matrices (what ``np.roots`` computes row by row)."""
    n, k = polys.shape
    out: NDArray[np.float64] = np.full((n, max(k - 1, 0)), np.nan)
    if k < 2:
        return out
    lead = polys[:, 0]
    full = np.abs(lead) > 1e-300
    if full.any() and k > 2:
        normal = polys[full, 1:] / lead[full, None]
        companion = np.zeros((int(full.sum()), k - 1, k - 1))
        companion[:, 0, :] = -normal
        companion[:, np.arange(1, k - 1), np.arange(k - 2)] = 1.0
        out[full] = _in_unit(np.linalg.eigvals(companion))
    elif full.any():
        out[full] = _in_unit((-polys[full, 1:] / lead[full, None]).astype(complex))
    for row in np.flatnonzero(~full):  # a lower degree: np.roots drops leading zeros
        roots = _in_unit(np.roots(polys[row]))
        out[row, : len(roots)] = roots
    return out


def _in_unit(roots: NDArray[Any]) -> NDArray[np.float64]:
    real = (np.abs(roots.imag) <= 1e-9) & (roots.real >= -ROOT_TOL) & (roots.real <= 1 + ROOT_TOL)
    return np.where(real, np.clip(roots.real, 0.0, 1.0), np.nan)


def _horner(poly: NDArray[np.float64], tau: NDArray[np.float64]) -> NDArray[np.float64]:
    """Each row of ``poly`` (N, m) at its row of ``tau`` (N, K)."""
    values = np.zeros_like(tau)
    for c in range(poly.shape[1]):
        values = values * tau + poly[:, c : c + 1]
    return values


def _segment_distance(
    coefficients: NDArray[np.float64], a: NDArray[np.float64], b: NDArray[np.float64]
) -> float:
    """The least distance from the path to the segment from ``a`` to ``b``: to its ends, and
    to its line wherever the path's projection falls on it (at the ends of the intervals, the
    critical points of the squared distance to the line and where the projection enters or
    leaves the segment)."""
    least = min(point_distance(coefficients, a), point_distance(coefficients, b))
    edge = b - a
    length = float(np.linalg.norm(edge))
    along, normal = edge / length, np.array([-edge[1], edge[0]]) / length
    dx = coefficients[..., 0].copy()
    dy = coefficients[..., 1].copy()
    dx[:, -1] -= a[0]
    dy[:, -1] -= a[1]
    side = normal[0] * dx + normal[1] * dy  # signed distance to the edge's line
    u = (along[0] * dx + along[1] * dy) / length  # where the projection falls, 0..1 on it
    squared = _squares(side)
    powers = np.arange(squared.shape[1] - 1, 0, -1)
    leaves = u.copy()
    leaves[:, -1] -= 1.0
    n = len(side)
    taus = np.concatenate(
        [
            np.zeros((n, 1)),
            np.ones((n, 1)),
            _unit_roots(squared[:, :-1] * powers),
            _unit_roots(u),
            _unit_roots(leaves),
        ],
        axis=1,
    )
    where = np.nan_to_num(taus)
    on = _horner(u, where)
    on_edge = ~np.isnan(taus) & (on >= -ROOT_TOL) & (on <= 1 + ROOT_TOL)
    if on_edge.any():
        least = min(least, float(np.abs(_horner(side, where))[on_edge].min()))
    return least


def wall_distance(coefficients: NDArray[np.float64], wall: Wall) -> float:
    """The least distance from the path to ``wall``'s boundary (its four edges)."""
    corners = wall.corners()
    return min(_segment_distance(coefficients, corners[i], corners[(i + 1) % 4]) for i in range(4))

"""Evaluating a collocation plan between its mesh points: locate the interval of each time and
sum the Lagrange basis of the interval's points. One helper for the leader's plan and the
team's."""

import numpy as np
from numpy.typing import ArrayLike, NDArray

from formation.planner.collocation import lagrange_basis


def locate(
    t: ArrayLike, duration: float, intervals: int
) -> tuple[NDArray[np.int64], NDArray[np.float64]]:
    """Per time (clipped to [0, duration]): its interval ``k`` and local time in [0, 1]."""
    times = np.clip(np.atleast_1d(np.asarray(t, dtype=float)), 0.0, duration)
    h = duration / intervals
    k = np.minimum((times / h).astype(int), intervals - 1)
    return k, times / h - k


def evaluate(
    points: NDArray[np.float64], nodes: NDArray[np.float64], t: ArrayLike, duration: float
) -> NDArray[np.float64]:
    """The polynomials through ``nodes`` (..., N, len(points), n) at ``points`` of each of N
    intervals, at times ``t``: ``(len(t), ..., n)``."""
    k, local = locate(t, duration, nodes.shape[-3])
    basis = lagrange_basis(points, local)
    values: NDArray[np.float64] = np.einsum("mj,...mjx->m...x", basis, nodes[..., k, :, :])
    return values

"""Evaluating a collocation plan between its mesh points: locate the interval of each time and
sum the Lagrange basis of the interval's points. One helper for the leader's plan and the
team's."""

import functools

import numpy as np
from numpy.typing import ArrayLike, NDArray

from formation.planner.collocation import lagrange_basis


def spaced(stop: float, count: int) -> NDArray[np.float64]:
    """``np.linspace(0.0, stop, count)`` bit for bit (its steps, then ``stop`` last), without
    its wrapper's dozen small operations: a re-solve asks for several."""
    step = stop / (count - 1) if count > 1 else 0.0
    if step == 0.0 or not np.isfinite(step):
        return np.linspace(0.0, stop, count)
    times = counting(count) * step
    if step < 0.0:
        times += 0.0  # linspace adds its start, turning -0.0 to 0.0
    times[-1] = stop
    return times


@functools.cache
def counting(count: int) -> NDArray[np.float64]:
    """``0.0, 1.0, … count − 1`` (read-only, made once per count)."""
    numbers = np.arange(count, dtype=float)
    numbers.flags.writeable = False
    return numbers


def locate(
    t: ArrayLike, duration: float, intervals: int
) -> tuple[NDArray[np.int64], NDArray[np.float64]]:
    """Per time (clipped to [0, duration]): its interval ``k`` and local time in [0, 1]."""
    times = np.asarray(t, dtype=float).reshape(-1)
    times = np.minimum(np.maximum(times, 0.0), duration)  # np.clip's values, without its wrapper
    steps = times / (duration / intervals)
    k = np.minimum(steps.astype(int), intervals - 1)
    return k, steps - k


def evaluate(
    points: NDArray[np.float64], nodes: NDArray[np.float64], t: ArrayLike, duration: float
) -> NDArray[np.float64]:
    """The polynomials through ``nodes`` (..., N, len(points), n) at ``points`` of each of N
    intervals, at times ``t``: ``(len(t), ..., n)``."""
    k, local = locate(t, duration, nodes.shape[-3])
    basis = lagrange_basis(points, local)
    values: NDArray[np.float64] = np.einsum("mj,...mjx->m...x", basis, nodes[..., k, :, :])
    return values

"""Which robot pairs can come close: a uniform grid over the positions at every ``stride``-th
sample, so that the collision check costs robots × neighbours, not robots². A pair whose
centres come within ``reach`` at any sample is within ``reach + 2 travel`` at the nearest grid
sample, ``travel`` the farthest any robot drives in ``stride`` steps; the grid finds every
pair within that."""

import numpy as np
from numpy.typing import NDArray

_OFFSETS = [(dx, dy) for dx in (-1, 0, 1) for dy in (-1, 0, 1)]
_SPAN = np.int64(1) << 31


def _close_in(points: NDArray[np.float64], cell: float) -> NDArray[np.int64]:
    """Pairs ``(P, 2)`` (first index smaller) of ``points`` (R, 2) less than ``cell`` apart."""
    cells = np.floor(points / cell).astype(np.int64)
    keys = cells[:, 0] * _SPAN + cells[:, 1]
    order = np.argsort(keys, kind="stable")
    sorted_keys = keys[order]
    found = []
    for dx, dy in _OFFSETS:
        wanted = (cells[:, 0] + dx) * _SPAN + (cells[:, 1] + dy)
        low = np.searchsorted(sorted_keys, wanted, side="left")
        high = np.searchsorted(sorted_keys, wanted, side="right")
        counts = high - low
        if not counts.any():
            continue
        first = np.repeat(np.arange(len(points)), counts)
        start = np.repeat(low - np.concatenate([[0], np.cumsum(counts)[:-1]]), counts)
        second = order[np.arange(counts.sum()) + start]
        keep = first < second
        found.append(np.stack([first[keep], second[keep]], axis=1))
    pairs = np.concatenate(found) if found else np.zeros((0, 2), dtype=np.int64)
    close = np.linalg.norm(points[pairs[:, 0]] - points[pairs[:, 1]], axis=1) < cell
    return np.asarray(pairs[close], dtype=np.int64)


def near_pairs(
    xy: NDArray[np.float64], reach: float, stride: int = 10
) -> tuple[NDArray[np.int64], NDArray[np.int64]]:
    """``(i, j)``: every pair of robots whose centres come within ``reach`` of each other at
    some sample of ``xy`` (T, R, 2), and perhaps a few more."""
    samples = len(xy)
    robots = xy.shape[1]
    step = np.linalg.norm(np.diff(xy, axis=0), axis=-1) if samples > 1 else np.zeros((0, robots))
    walked = np.concatenate([np.zeros((1, robots)), np.cumsum(step, axis=0)])
    ahead = walked[np.minimum(np.arange(samples) + stride, samples - 1)] - walked
    travel = float(ahead.max()) if ahead.size else 0.0
    cell = reach + 2 * travel + 1e-9
    found = [_close_in(xy[k], cell) for k in range(0, samples, stride)]
    if (samples - 1) % stride:
        found.append(_close_in(xy[-1], cell))
    pairs = np.unique(np.concatenate(found), axis=0) if found else np.zeros((0, 2), np.int64)
    return pairs[:, 0], pairs[:, 1]

"""String stability: the peak over frequency (the H∞ norm) of each link's and each path's
turn-rate gain in the linearised loop (continuous, or sampled as it runs: the model of the
gains :mod:`formation.control.analysis.stability` reports), where a leader's turn grows or
fades down the formation graph."""

from dataclasses import dataclass

import numpy as np
from numpy.typing import NDArray

from formation.control.analysis.response import Loop, robot_responses
from formation.control.analysis.stability import _linearised
from formation.control.laws.slots import TRAIL_LINKS
from formation.control.model.formation import Formation, TrailLaw


@dataclass(frozen=True)
class StringStability:
    """The peak over frequency of each follower's turn-rate gain (formation order): per link
    (from the nearest of its leaders, by the larger of their gains) and per path (from the
    lead robot), with the frequencies (Hz) where they peak, as analysed at ``v`` over
    ``frequencies`` of the ``loop`` (continuous, or sampled: then the grid should end at
    its Nyquist frequency). A formation is string-stable when no link's peak is above 1."""

    names: tuple[str, ...]
    link_peak: NDArray[np.float64]
    link_frequency: NDArray[np.float64]
    path_peak: NDArray[np.float64]
    path_frequency: NDArray[np.float64]
    frequencies: NDArray[np.float64]
    v: float
    loop: Loop

    @property
    def stable(self) -> NDArray[np.bool_]:
        """Per follower: its link's peak gain at most 1 (to the grid's rounding)."""
        return np.asarray(self.link_peak <= 1 + 1e-9)


def string_stability(
    formation: Formation,
    v: float,
    frequencies: NDArray[np.float64] | None = None,
    *,
    loop: Loop | None = None,
) -> StringStability:
    """The H∞ norm of each link and path of ``formation`` driving straight at ``v`` (m/s):
    the largest turn-rate gain over ``frequencies`` (Hz; by default 400 points from 10⁻⁴ to
    10² Hz, log-spaced) of the linearised ``loop`` (by default continuous), as
    :func:`frequency_response` and
    :func:`~formation.control.analysis.delay.delayed_response` compute it."""
    grid = np.logspace(-4, 2, 400) if frequencies is None else np.asarray(frequencies, dtype=float)
    loop = Loop() if loop is None else loop
    lin = _linearised(formation, v, None)
    if lin.links:
        if loop.period is not None:
            raise ValueError(
                "the sampled analysis takes no trail followers (their links are states)"
            )
        structure = _structure(lin.a, _blocks(formation))
        response = [_forward(structure, lin.b[:, 1], 2j * np.pi * f) for f in grid]
        commands = np.array([(lin.c @ x + lin.d[:, 1]).reshape(-1, 2) for x in response])
    else:
        _, commands = robot_responses(formation, v, grid, loop, lin.x0)
    gains = np.abs(commands[:, 1:, 1])
    index = {f.name: j for j, f in enumerate(formation.followers)}
    ahead = np.ones_like(gains)
    for j, f in enumerate(formation.followers):
        parents = [index[n] for n in f.law.leaders if n in index]
        if parents:
            ahead[:, j] = gains[:, parents].max(axis=1)
    # Where the leaders barely move (a deep chain far above its bandwidth), their ratio is
    # rounding over rounding: a link's gain counts where its leaders' is above 1e-6.
    counted = ahead > 1e-6
    link = np.divide(gains, ahead, out=np.zeros_like(gains), where=counted)
    link_at, path_at = link.argmax(axis=0), gains.argmax(axis=0)
    columns = np.arange(gains.shape[1])
    return StringStability(
        names=tuple(f.name for f in formation.followers),
        link_peak=link[link_at, columns],
        link_frequency=grid[link_at],
        path_peak=gains[path_at, columns],
        path_frequency=grid[path_at],
        frequencies=grid,
        v=v,
        loop=loop,
    )


def _blocks(formation: Formation) -> list[NDArray[np.int64]]:
    """Each robot's states (its pose, and a trail follower's links), leaders before their
    followers: the order in which the linearised loop is block lower-triangular."""
    robots = len(formation.names)
    links, k = {}, 3 * robots
    for j, f in enumerate(formation.followers):
        if isinstance(f.law, TrailLaw):
            links[j] = np.arange(k, k + TRAIL_LINKS)
            k += TRAIL_LINKS
    found = [np.arange(3)]
    for j in formation.order:
        pose = np.arange(3 * (j + 1), 3 * (j + 2))
        found.append(np.concatenate([pose, links[j]]) if j in links else pose)
    return found


@dataclass(frozen=True)
class _Block:
    """One robot's rows of the linearised loop: its states, the states they depend on, and
    the two parts of ``a`` between them."""

    rows: NDArray[np.int64]
    inputs: NDArray[np.int64]
    own: NDArray[np.float64]
    coupling: NDArray[np.float64]


def _structure(a: NDArray[np.float64], blocks: list[NDArray[np.int64]]) -> list[_Block]:
    found = []
    for rows in blocks:
        band = a[rows]
        inputs = np.setdiff1d(np.flatnonzero(band.any(axis=0)), rows)
        found.append(_Block(rows, inputs, band[:, rows], band[:, inputs]))
    return found


def _forward(structure: list[_Block], b: NDArray[np.float64], s: complex) -> NDArray[np.complex128]:
    """``(s I − a)⁻¹ b`` by forward substitution over the blocks: a follower's states depend
    on its own and its leaders' only, so each block is solved after those before it (a dense
    solve of a 1001-robot star took seconds per frequency)."""
    x = np.zeros(len(b), dtype=complex)
    for block in structure:
        rhs = b[block.rows] + block.coupling @ x[block.inputs]
        x[block.rows] = np.linalg.solve(s * np.eye(len(block.rows)) - block.own, rhs)
    return x

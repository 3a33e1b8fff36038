"""The obstacle constraints of the collocation NLP, in CasADi: discs (moving at constant
velocity) by their squared distance, walls (rectangles) by a line per position between it and
the wall."""

import casadi as ca


def wall_margin(q: ca.SX, plane: ca.SX, clearance: ca.SX) -> ca.SX:
    """How far (≥ 0 when it holds) the position ``q`` is beyond a wall's line ``plane = [n_x,
    n_y, c]`` (a unit normal and the wall's support ``c = max n·v`` over its corners) less
    the ``clearance``. The wall lies on the line's other side, so a position beyond it by the
    clearance is at least that far from the wall: a conservative, linear constraint, exact
    where the line is the one through the wall's nearest point (the planner re-derives the
    lines from each solution until they settle)."""
    return ca.dot(plane[:2], q) - plane[2] - clearance


def disc_clearances(
    positions: list[ca.SX],
    discs: ca.SX,
    moving: tuple[list[ca.SX], ca.SX] | None = None,
) -> list[ca.SX]:
    """``|q − centre|² − grown²`` (≥ 0 outside) of every position and disc ``i`` whose ``(x,
    y, grown radius)`` is ``discs[3i : 3i + 3]``; with ``moving = (times, velocities)`` the
    centre moves at ``velocities[2i : 2i + 2]`` and position ``k`` is at ``times[k]``."""
    clearances = []
    for i in range(discs.numel() // 3):
        centre, grown = discs[3 * i : 3 * i + 2], discs[3 * i + 2]
        if moving is None:
            clearances += [ca.sumsqr(q - centre) - grown**2 for q in positions]
            continue
        times, velocities = moving
        drift = velocities[2 * i : 2 * i + 2]
        clearances += [
            ca.sumsqr(q - (centre + t * drift)) - grown**2
            for q, t in zip(positions, times, strict=True)
        ]
    return clearances


def stage_avoidance(discs: int, walls: int, positions: int) -> ca.Function:
    """``(xy (2, m), t (m), discs (3·discs), velocities (2·discs), clearances (walls), lines
    (3·walls·m)) -> rows``: per position in turn its disc clearances, then its wall margins
    (line ``[n_x, n_y, c]`` of position ``q`` and wall ``i`` at ``3 (q·walls + i)``)."""
    xy, t = ca.SX.sym("xy", 2, positions), ca.SX.sym("t", positions)
    centres, drifts = ca.SX.sym("discs", 3 * discs), ca.SX.sym("velocities", 2 * discs)
    clearances, lines = ca.SX.sym("clearances", walls), ca.SX.sym("lines", 3 * walls * positions)
    rows: list[ca.SX] = []
    for q in range(positions):
        rows += disc_clearances([xy[:, q]], centres, ([t[q]], drifts))
        for i in range(walls):
            line = lines[3 * (q * walls + i) : 3 * (q * walls + i) + 3]
            rows.append(wall_margin(xy[:, q], line, clearances[i]))
    inputs = [xy, t, centres, drifts, clearances, lines]
    return ca.Function("avoidance", inputs, [ca.vertcat(*rows)])

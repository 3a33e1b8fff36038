"""The obstacle constraints of the collocation NLP, in CasADi: discs (moving at constant
velocity) by their squared distance, walls (rectangles) by a separating line per position."""

import casadi as ca

WALL_PARAMS = 6
"""Per wall in ``p``: centre x, y, half-length, half-width, angle, clearance."""


def wall_corners(wall: ca.SX) -> tuple[ca.SX, ca.SX]:
    """The corners (2, 4) of a wall given by its ``WALL_PARAMS`` parameters, and its
    clearance."""
    cx, cy, a, b, angle, clearance = (wall[i] for i in range(WALL_PARAMS))
    c, s = ca.cos(angle), ca.sin(angle)
    corners = [
        ca.vertcat(cx + c * u - s * v, cy + s * u + c * v)
        for u, v in ((a, b), (-a, b), (-a, -b), (a, -b))
    ]
    return ca.horzcat(*corners), clearance


def wall_separations(
    positions: list[ca.SX], planes: list[ca.SX], corners: ca.SX, clearance: ca.SX
) -> list[ca.SX]:
    """Separating lines (≥ 0 when they hold) between each position and a wall of ``corners``
    (2, 4) (:func:`wall_corners`): a normal ``n`` with ``|n| ≤ 1`` and an offset ``c`` per position
    (``planes[k] = [n_x, n_y, c]``) with the corners on one side (``n·v ≤ c``) and the
    position at least the ``clearance`` beyond (``n·q − c ≥ clearance``, so its distance to
    the line, ``(n·q − c)/|n|``, is too). Such a line exists exactly when the position is
    that far from the rectangle."""
    found = []
    for q, plane in zip(positions, planes, strict=True):
        n, offset = plane[:2], plane[2]
        found.append(ca.vertcat(ca.dot(n, q) - offset - clearance))
        found.append(offset - ca.mtimes(corners.T, n))
        found.append(ca.vertcat(1 - ca.sumsqr(n)))
    return found


def disc_clearances(
    positions: list[ca.SX],
    p: ca.SX,
    obstacles: int,
    moving: tuple[list[ca.SX], ca.SX] | None = None,
) -> list[ca.SX]:
    """``|q − centre|² − grown²`` (≥ 0 outside) of every position and obstacle ``i`` whose
    ``(x, y, grown radius)`` is ``p[2 + 3i : 5 + 3i]``; with ``moving = (times, velocities)``
    the centre moves at ``velocities[2i : 2i + 2]`` and position ``k`` is at ``times[k]``."""
    clearances = []
    for i in range(obstacles):
        centre, grown = p[2 + 3 * i : 4 + 3 * i], p[4 + 3 * i]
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

"""The safety filter's two exact 2-D programs, solved by enumerating their candidates in a
fixed number of operations (:mod:`.barrier` states what they compute and why).

Both act on a command ``z`` (2,) under half-planes ``a · z ≥ b`` given as ``(a, b, used)``
rows and a box. :func:`least_cost` is the QP ``min |z − nominal|²``; :func:`most_slack` the
LP ``max_z min_i (a_i · z − b_i)`` over the box, the command that best meets rows no command
of the box meets all of."""

import casadi as ca

TOLERANCE = 1e-6
"""Relative slack of a candidate's feasibility test: above float's rounding (6e-8), so that the
float build of the exported controller judges a candidate on a constraint as the simulation
does (at 1e-9 it picked another candidate, and its speed jumped by 0.17 m/s)."""
TIE = 1e-9
"""Least slacks (m/s) within this of each other tie in :func:`most_slack`: the one nearer the
nominal is kept, so that rounding does not flip the command between equally good corners."""
UNUSED = 1e300
"""The slack of an unused row: never the least."""

Row = tuple[ca.SX, ca.SX, ca.SX]
Plane = tuple[ca.SX, ca.SX]


def _cost(u: ca.SX, nominal_u: ca.SX) -> ca.SX:
    return (u[0] - nominal_u[0]) ** 2 + (u[1] - nominal_u[1]) ** 2


def _meet(a1: ca.SX, b1: ca.SX, a2: ca.SX, b2: ca.SX) -> tuple[ca.SX, ca.SX]:
    """The point where ``a1 · u = b1`` and ``a2 · u = b2``, and whether the lines cross."""
    det = a1[0] * a2[1] - a1[1] * a2[0]
    crossing = ca.fabs(det) > 1e-12
    safe = ca.if_else(crossing, det, 1.0)
    return ca.vertcat((b1 * a2[1] - b2 * a1[1]) / safe, (a1[0] * b2 - a2[0] * b1) / safe), crossing


def _in_use(rows: list[Row]) -> list[Plane]:
    return [(a, ca.if_else(on, b, -UNUSED)) for a, b, on in rows]


def _feasible(u: ca.SX, among: list[Plane]) -> ca.SX:
    ok: ca.SX = ca.SX(1.0)
    for a, b in among:
        ok = ca.logic_and(ok, a[0] * u[0] + a[1] * u[1] - b + TOLERANCE * (1 + ca.fabs(b)) >= 0)
    return ok


def meets(nominal_u: ca.SX, rows: list[Row]) -> ca.SX:
    """Whether ``nominal_u`` meets every used row: :func:`least_cost`'s ``nominal_feasible``,
    by the same operations, without its candidates."""
    return _feasible(nominal_u, _in_use(rows))


def least_cost(nominal_u: ca.SX, rows: list[Row], box: list[Plane]) -> tuple[ca.SX, ca.SX, ca.SX]:
    """The least-cost feasible candidate ``(u, nominal_feasible, found)`` of
    ``min |u − nominal_u|²`` over the used ``rows`` and the ``box`` half-planes ``a · u ≥ b``
    (the box is not asked of the nominal): the nominal, its projection onto each line, and
    the intersection of each pair of lines."""
    barrier = _in_use(rows)
    planes = barrier + box
    nominal_ok = _feasible(nominal_u, barrier)
    candidates: list[tuple[ca.SX, ca.SX]] = []
    for a, b in planes:
        gap = b - (a[0] * nominal_u[0] + a[1] * nominal_u[1])
        norm = a[0] * a[0] + a[1] * a[1]
        candidates.append((nominal_u + a * (gap / ca.fmax(norm, 1e-300)), norm > 0))
    for i in range(len(planes)):
        for j in range(i + 1, len(planes)):
            candidates.append(_meet(*planes[i], *planes[j]))
    best_cost: ca.SX = ca.SX(1e300)
    best_u: ca.SX = nominal_u
    found: ca.SX = ca.SX(0.0)
    for u, valid in candidates:
        cost = _cost(u, nominal_u)
        better = ca.logic_and(ca.logic_and(valid, _feasible(u, planes)), cost < best_cost)
        best_cost = ca.if_else(better, cost, best_cost)
        best_u = ca.if_else(better, u, best_u)
        found = ca.logic_or(found, better)
    return best_u, nominal_ok, found


def _edge_candidates(
    rows: list[Row], bounds: tuple[ca.SX, ca.SX, ca.SX, ca.SX]
) -> list[tuple[ca.SX, ca.SX]]:
    """Where two used rows' slacks are equal on an edge of the box."""
    lo0, hi0, lo1, hi1 = bounds
    out: list[tuple[ca.SX, ca.SX]] = []
    for i in range(len(rows)):
        for j in range(i + 1, len(rows)):
            (ai, bi, oi), (aj, bj, oj) = rows[i], rows[j]
            da, db, both = ai - aj, bi - bj, ca.logic_and(oi, oj)
            for fixed, free in ((0, 1), (1, 0)):
                ok = ca.logic_and(both, ca.fabs(da[free]) > 1e-12)
                step = ca.if_else(ok, da[free], 1.0)
                for c in (lo0, hi0) if fixed == 0 else (lo1, hi1):
                    other = (db - da[fixed] * c) / step
                    u = ca.vertcat(c, other) if fixed == 0 else ca.vertcat(other, c)
                    out.append((u, ok))
    return out


def most_slack(
    nominal_u: ca.SX, rows: list[Row], bounds: tuple[ca.SX, ca.SX, ca.SX, ca.SX]
) -> ca.SX:
    """The command of the box ``bounds = (lo0, hi0, lo1, hi1)`` that maximises the least
    slack ``a · u − b`` of the used ``rows`` (of equal ones, the nearest ``nominal_u``).

    The program ``max t`` over ``(u, t)`` with ``a_i · u − b_i ≥ t`` in the box is a linear
    program whose optimum lies at a vertex: three of its constraints active, each vertex a
    box corner, a point of a box edge where two rows' slacks are equal, or a point where three
    rows' slacks are. All are enumerated, and the box-feasible one of greatest least slack
    kept."""
    lo0, hi0, lo1, hi1 = bounds
    candidates = [(ca.vertcat(x, y), ca.SX(1.0)) for x in (lo0, hi0) for y in (lo1, hi1)]
    candidates += _edge_candidates(rows, bounds)
    for i in range(len(rows)):
        for j in range(i + 1, len(rows)):
            for k in range(j + 1, len(rows)):
                (ai, bi, oi), (aj, bj, oj), (ak, bk, ok) = rows[i], rows[j], rows[k]
                u, crossing = _meet(ai - aj, bi - bj, ai - ak, bi - bk)
                candidates.append(
                    (u, ca.logic_and(crossing, ca.logic_and(oi, ca.logic_and(oj, ok))))
                )
    best_u: ca.SX = ca.vertcat(ca.fmax(lo0, ca.fmin(hi0, nominal_u[0])), lo1)
    best_t: ca.SX = ca.SX(-UNUSED)
    best_cost: ca.SX = ca.SX(UNUSED)
    for u, valid in candidates:
        inside = ca.logic_and(
            ca.logic_and(u[0] >= lo0 - TIE, u[0] <= hi0 + TIE),
            ca.logic_and(u[1] >= lo1 - TIE, u[1] <= hi1 + TIE),
        )
        least: ca.SX = ca.SX(UNUSED)
        for a, b, on in rows:
            least = ca.fmin(least, ca.if_else(on, a[0] * u[0] + a[1] * u[1] - b, UNUSED))
        cost = _cost(u, nominal_u)
        higher = least > best_t + TIE
        level = ca.logic_and(least >= best_t - TIE, cost < best_cost)
        better = ca.logic_and(ca.logic_and(valid, inside), ca.logic_or(higher, level))
        best_t = ca.if_else(better, ca.fmax(best_t, least), best_t)
        best_cost = ca.if_else(better, cost, best_cost)
        best_u = ca.if_else(better, u, best_u)
    return ca.vertcat(ca.fmax(lo0, ca.fmin(hi0, best_u[0])), ca.fmax(lo1, ca.fmin(hi1, best_u[1])))

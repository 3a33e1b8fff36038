"""The safety filter's command (:mod:`.barrier` states what it computes and why): the 2-D
program the barrier rows and the box of reachable commands make, its fast path where the
nominal command meets every row as it is, and its exact solution otherwise."""

from dataclasses import dataclass

import casadi as ca

from formation.control.laws.barrier import (
    NEIGHBOURS,
    FilterParam,
    Headings,
    Sensed,
    Status,
    barrier_rows,
)
from formation.control.laws.enumeration import least_cost, meets, most_slack
from formation.control.laws.slots import NO_COMMAND, NO_LIMIT, Shared
from formation.control.laws.staging import Staging

Box = tuple[ca.SX, ca.SX, ca.SX, ca.SX]
"""``(v_lo, v_hi, ω_lo, ω_hi)``."""
OWN_REACH = 2.0
"""The filter's own box, on each side the limits leave open, reaches from the nominal this
many times the sum of the corrections its constraints ask one by one (docs/safety.md)."""


@dataclass(frozen=True)
class FilterArguments:
    """What the filter takes: the robot's ``pose``, the ``nominal`` ``[v, ω]`` its law asks
    for, the command it applied ``last``, ``span`` s ago (``NO_COMMAND``: none), what it
    ``sensed``, the ``shared`` numbers, the filter's ``params`` (:class:`FilterParam`) and
    the ``headings``' cos and sin of its pose and its neighbour rows."""

    pose: ca.SX
    nominal: ca.SX
    last: ca.SX
    span: ca.SX
    sensed: Sensed
    shared: ca.SX
    params: ca.SX
    headings: Headings


def _moves_freely(rate: ca.SX, last: ca.SX) -> ca.SX:
    """Whether a command may move from ``last`` without bound: no acceleration limit
    ``rate`` is set, or no command was applied yet."""
    return ca.logic_or(rate > NO_LIMIT / 2, last[0] > NO_COMMAND / 2)


def _box(last: ca.SX, span: ca.SX, shared: ca.SX) -> Box:
    """The limits, and where a command was applied and the acceleration limit is set, its
    reach over ``span`` s."""
    bounds = []
    limits = (
        (shared[Shared.V_MIN], shared[Shared.V_MAX], shared[Shared.A_MAX]),
        (-shared[Shared.W_MAX], shared[Shared.W_MAX], shared[Shared.ALPHA_MAX]),
    )
    for k, (low, high, rate) in enumerate(limits):
        free = _moves_freely(rate, last)
        reach = rate * span
        lo = ca.if_else(free, low, ca.fmax(low, last[k] - reach))
        hi = ca.if_else(free, high, ca.fmin(high, last[k] + reach))
        bounds += [lo, ca.fmax(lo, hi)]
    return bounds[0], bounds[1], bounds[2], bounds[3]


def _rate_limited(nominal: ca.SX, last: ca.SX, span: ca.SX, shared: ca.SX) -> ca.SX:
    """``nominal`` moved from ``last`` by at most the acceleration limits over ``span``, as a
    follower's kernel moves its law's command (so a follower's comes through unchanged; the
    lead robot's plan, which does not know what the filter did, is brought back gradually)."""
    parts = []
    for k, rate in enumerate((shared[Shared.A_MAX], shared[Shared.ALPHA_MAX])):
        bound = rate * span
        limited = ca.fmax(last[k] - bound, ca.fmin(last[k] + bound, nominal[k]))
        parts.append(ca.if_else(_moves_freely(rate, last), nominal[k], limited))
    return ca.vertcat(*parts)


def _corrections(target: ca.SX, planes: list[tuple[ca.SX, ca.SX, ca.SX]]) -> ca.SX:
    """The sum, over the used constraints ``target`` misses, of each one's distance from it
    (m/s of ``z``): what each would move the command by on its own."""
    total: ca.SX = ca.SX(0.0)
    for a, b, on in planes:
        gap = ca.fmax(b - (a[0] * target[0] + a[1] * target[1]), 0)
        norm = ca.sqrt(ca.fmax(a[0] * a[0] + a[1] * a[1], 1e-12))
        total = total + ca.if_else(on, gap / norm, 0.0)
    return total


def _closed(limits: Box, wanted: ca.SX, reach: ca.SX, weight: ca.SX) -> Box:
    """``limits`` with each side they leave open at ``wanted`` ± ``reach`` (m/s of ``z``: a
    turn rate's ``reach / weight``)."""
    bounds = []
    for k, scale in enumerate((ca.SX(1.0), weight)):
        lo, hi = limits[2 * k], limits[2 * k + 1]
        # Not ``lo < -NO_LIMIT / 2``: the float build's NO_LIMIT is inf, and -inf < -inf.
        lo = ca.if_else(
            ca.logic_not(lo > -NO_LIMIT / 2), ca.fmin(wanted[k] - reach / scale, hi), lo
        )
        hi = ca.if_else(ca.logic_not(hi < NO_LIMIT / 2), ca.fmax(wanted[k] + reach / scale, lo), hi)
        bounds += [lo, hi]
    return bounds[0], bounds[1], bounds[2], bounds[3]


@dataclass(frozen=True)
class _Program:
    """The filter's 2-D program in ``z = (v, weight ω)``: the command ``wanted`` (the nominal
    within the acceleration limits) as ``target``, the barrier ``planes``, the ``limits``' box
    and the ``box`` the program is solved in (the limits' where they bound it, else closed
    by the filter's own bound)."""

    wanted: ca.SX
    target: ca.SX
    planes: list[tuple[ca.SX, ca.SX, ca.SX]]
    limits: Box
    box: Box
    weight: ca.SX


def _program(
    x: FilterArguments, *, obstacles: bool = True, neighbours: int = NEIGHBOURS
) -> _Program:
    e, weight = x.params[FilterParam.PROJECTION], x.params[FilterParam.TURN]
    c, s = x.headings.own[0], x.headings.own[1]
    rows = barrier_rows(
        x.pose, x.sensed, x.shared, x.params, x.headings, obstacles=obstacles, neighbours=neighbours
    )
    # In z = (v, weight ω) the castor velocity is u = z1 (c, s) + (e / weight) z2 (−s, c).
    planes = [
        (ca.vertcat(a[0] * c + a[1] * s, (a[1] * c - a[0] * s) * (e / weight)), b, on)
        for a, b, on in rows
    ]
    wanted = _rate_limited(x.nominal, x.last, x.span, x.shared)
    target = ca.vertcat(wanted[0], weight * wanted[1])
    limits = _box(x.last, x.span, x.shared)
    reach = OWN_REACH * _corrections(target, planes)
    return _Program(wanted, target, planes, limits, _closed(limits, wanted, reach, weight), weight)


def _kept(program: _Program, nominal: ca.SX) -> ca.SX:
    """The status of a command that meets every constraint as it is."""
    wanted = program.wanted
    moved = ca.logic_or(wanted[0] != nominal[0], wanted[1] != nominal[1])
    return ca.if_else(moved, float(Status.CHANGED), float(Status.NOMINAL))


def screened(
    x: FilterArguments, *, obstacles: bool = True, neighbours: int = NEIGHBOURS
) -> tuple[ca.SX, ca.SX, ca.SX]:
    """The filter's fast path: ``(command, status, safe)``, where ``safe`` (1) says the
    command (the nominal within the acceleration limits) meets every barrier constraint, and
    then ``command`` and ``status`` are :func:`safety_filter`'s, bit for bit (the same
    operations); where it is 0 only :func:`safety_filter` has the answer. It leaves out the
    programs' candidates, most of the filter's work; without ``obstacles`` the obstacle rows
    too, and the neighbour rows past the first ``neighbours``: it is the same where those
    are not used (an unused row meets every finite command)."""
    program = _program(x, obstacles=obstacles, neighbours=neighbours)
    safe = meets(program.target, program.planes)
    return program.wanted, _kept(program, x.nominal), safe


def safety_filter(x: FilterArguments, *, staging: Staging | None = None) -> tuple[ca.SX, ca.SX]:
    """The filtered ``[v, ω]`` and its :class:`Status` code; ``staging`` evaluates the
    programs' candidates (:mod:`.staging`; inline by default)."""
    program = _program(x)
    planes, target, wanted, weight = program.planes, program.target, program.wanted, program.weight
    v_lo, v_hi, w_lo, w_hi = program.box
    one, zero = ca.SX(1.0), ca.SX(0.0)
    box = [
        (ca.vertcat(one, zero), v_lo),
        (ca.vertcat(-one, zero), -v_hi),
        (ca.vertcat(zero, one), weight * w_lo),
        (ca.vertcat(zero, -one), -weight * w_hi),
    ]
    z, nominal_ok, found = least_cost(target, planes, box, staging=staging)
    v = ca.fmax(v_lo, ca.fmin(v_hi, z[0]))
    w = ca.fmax(w_lo, ca.fmin(w_hi, z[1] / weight))
    bounds = (v_lo, v_hi, weight * w_lo, weight * w_hi)
    best = most_slack(target, planes, bounds, staging=staging)
    best_command = ca.vertcat(best[0], ca.fmax(w_lo, ca.fmin(w_hi, best[1] / weight)))
    # Where the limits leave the box open the fallback brakes, as it did without a bound.
    l_v_lo, l_v_hi, l_w_lo, l_w_hi = program.limits
    bounded = ca.logic_and(
        ca.fmax(-l_v_lo, l_v_hi) < NO_LIMIT / 2, ca.fmax(-l_w_lo, l_w_hi) < NO_LIMIT / 2
    )
    braking = ca.vertcat(ca.fmax(l_v_lo, ca.fmin(l_v_hi, 0)), ca.fmax(l_w_lo, ca.fmin(l_w_hi, 0)))
    fallback = ca.if_else(bounded, best_command, braking)
    changed = ca.if_else(found, ca.vertcat(v, w), fallback)
    command = ca.if_else(nominal_ok, wanted, changed)
    status = ca.if_else(
        nominal_ok,
        _kept(program, x.nominal),
        ca.if_else(found, float(Status.CHANGED), float(Status.BRAKING)),
    )
    return command, status

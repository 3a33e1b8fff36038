"""The safety filter's command (:mod:`.barrier` states what it computes and why): the 2-D
program the barrier rows and the box of reachable commands make, its fast path where the
nominal command meets every row as it is, and its exact solution otherwise."""

from dataclasses import dataclass

import casadi as ca

from formation.control.laws.barrier import FilterParam, Sensed, Status, barrier_rows
from formation.control.laws.enumeration import least_cost, meets, most_slack
from formation.control.laws.slots import NO_COMMAND, NO_LIMIT, Shared


def _box(last: ca.SX, span: ca.SX, shared: ca.SX) -> tuple[ca.SX, ca.SX, ca.SX, ca.SX]:
    """``(v_lo, v_hi, ω_lo, ω_hi)``: the limits, and where a command was applied and the
    acceleration limit is set, its reach over ``span`` s."""
    bounds = []
    limits = (
        (shared[Shared.V_MIN], shared[Shared.V_MAX], shared[Shared.A_MAX]),
        (-shared[Shared.W_MAX], shared[Shared.W_MAX], shared[Shared.ALPHA_MAX]),
    )
    for k, (low, high, rate) in enumerate(limits):
        free = ca.logic_or(rate > NO_LIMIT / 2, last[0] > NO_COMMAND / 2)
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
        free = ca.logic_or(rate > NO_LIMIT / 2, last[0] > NO_COMMAND / 2)
        parts.append(ca.if_else(free, nominal[k], limited))
    return ca.vertcat(*parts)


@dataclass(frozen=True)
class _Program:
    """The filter's 2-D program in ``z = (v, weight ω)``: the command ``wanted`` (the nominal
    within the acceleration limits) as ``target``, the barrier ``planes`` and the box."""

    wanted: ca.SX
    target: ca.SX
    planes: list[tuple[ca.SX, ca.SX, ca.SX]]
    box: tuple[ca.SX, ca.SX, ca.SX, ca.SX]
    weight: ca.SX


def _program(
    pose: ca.SX,
    nominal: ca.SX,
    last: ca.SX,
    span: ca.SX,
    sensed: Sensed,
    shared: ca.SX,
    params: ca.SX,
) -> _Program:
    e, weight = params[FilterParam.PROJECTION], params[FilterParam.TURN]
    c, s = ca.cos(pose[2]), ca.sin(pose[2])
    rows = barrier_rows(pose, sensed, shared, params)
    # In z = (v, weight ω) the castor velocity is u = z1 (c, s) + (e / weight) z2 (−s, c).
    planes = [
        (ca.vertcat(a[0] * c + a[1] * s, (a[1] * c - a[0] * s) * (e / weight)), b, on)
        for a, b, on in rows
    ]
    wanted = _rate_limited(nominal, last, span, shared)
    target = ca.vertcat(wanted[0], weight * wanted[1])
    return _Program(wanted, target, planes, _box(last, span, shared), weight)


def _kept(program: _Program, nominal: ca.SX) -> ca.SX:
    """The status of a command that meets every constraint as it is."""
    wanted = program.wanted
    moved = ca.logic_or(wanted[0] != nominal[0], wanted[1] != nominal[1])
    return ca.if_else(moved, float(Status.CHANGED), float(Status.NOMINAL))


def screened(
    pose: ca.SX,
    nominal: ca.SX,
    last: ca.SX,
    span: ca.SX,
    sensed: Sensed,
    shared: ca.SX,
    params: ca.SX,
) -> tuple[ca.SX, ca.SX, ca.SX]:
    """The filter's fast path: ``(command, status, safe)``, where ``safe`` (1) says the
    command (the nominal within the acceleration limits) meets every barrier constraint, and
    then ``command`` and ``status`` are :func:`safety_filter`'s, bit for bit (the same
    operations); where it is 0 only :func:`safety_filter` has the answer. It leaves out the
    programs' candidates, most of the filter's work."""
    program = _program(pose, nominal, last, span, sensed, shared, params)
    safe = meets(program.target, program.planes)
    return program.wanted, _kept(program, nominal), safe


def safety_filter(
    pose: ca.SX,
    nominal: ca.SX,
    last: ca.SX,
    span: ca.SX,
    sensed: Sensed,
    shared: ca.SX,
    params: ca.SX,
) -> tuple[ca.SX, ca.SX]:
    """The filtered ``[v, ω]`` and its :class:`Status` code: ``nominal`` the law's command,
    ``last`` the command applied ``span`` s ago (what the acceleration limits move from)."""
    program = _program(pose, nominal, last, span, sensed, shared, params)
    planes, target, wanted, weight = program.planes, program.target, program.wanted, program.weight
    v_lo, v_hi, w_lo, w_hi = program.box
    one, zero = ca.SX(1.0), ca.SX(0.0)
    box = [
        (ca.vertcat(one, zero), v_lo),
        (ca.vertcat(-one, zero), -v_hi),
        (ca.vertcat(zero, one), weight * w_lo),
        (ca.vertcat(zero, -one), -weight * w_hi),
    ]
    z, nominal_ok, found = least_cost(target, planes, box)
    v = ca.fmax(v_lo, ca.fmin(v_hi, z[0]))
    w = ca.fmax(w_lo, ca.fmin(w_hi, z[1] / weight))
    best = most_slack(target, planes, (v_lo, v_hi, weight * w_lo, weight * w_hi))
    best_command = ca.vertcat(best[0], ca.fmax(w_lo, ca.fmin(w_hi, best[1] / weight)))
    bounded = ca.logic_and(ca.fmax(-v_lo, v_hi) < NO_LIMIT / 2, ca.fmax(-w_lo, w_hi) < NO_LIMIT / 2)
    braking = ca.vertcat(ca.fmax(v_lo, ca.fmin(v_hi, 0)), ca.fmax(w_lo, ca.fmin(w_hi, 0)))
    fallback = ca.if_else(bounded, best_command, braking)
    changed = ca.if_else(found, ca.vertcat(v, w), fallback)
    command = ca.if_else(nominal_ok, wanted, changed)
    status = ca.if_else(
        nominal_ok,
        _kept(program, nominal),
        ca.if_else(found, float(Status.CHANGED), float(Status.BRAKING)),
    )
    return command, status

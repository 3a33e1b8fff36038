"""The safety filter on the VM: what ``formation_filter_command`` (``controller.c``) does, in
the same order, so that both backends pick the same neighbours and compute the same command
bit for bit."""

from dataclasses import dataclass

import casadi as ca

from formation.control.engine.kernels import KernelSet
from formation.control.laws.barrier import (
    NEIGHBOUR,
    NEIGHBOURS,
    OBSTACLES,
    FilterParam,
    heading_of,
)
from formation.control.laws.slots import OBSTACLE


@dataclass(frozen=True)
class Surroundings:
    """What a pass's filters sense: every robot's pose, the commands they last applied (the
    lead robot's first; updated in the pass's order), the obstacles now and ``span`` s
    before."""

    poses: list[ca.SX]
    applied: list[ca.SX]
    now: list[ca.SX]
    before: list[ca.SX]
    span: ca.SX


def _after(q: ca.SX, i: int, q0: ca.SX, i0: ca.SX) -> ca.SX:
    return ca.logic_or(q > q0, ca.logic_and(q == q0, i > i0))


def _nearest(
    keys: list[tuple[int, ca.SX]], rows: list[ca.SX], within: ca.SX, slots: int, width: int
) -> tuple[list[ca.SX], list[ca.SX]]:
    """The rows of the ``slots`` smallest ``(key, index)`` within ``within`` (zeros past the
    last found) and whether each slot is used."""
    picked, last_i = ca.SX(-1.0), ca.SX(-1.0)
    chosen, used = [], []
    for _ in range(slots):
        found, best = ca.SX(-1.0), ca.SX(0.0)
        row = ca.SX.zeros(width)
        for (i, q), candidate in zip(keys, rows, strict=True):
            eligible = ca.logic_and(
                q <= within, ca.logic_or(last_i < 0, _after(q, i, picked, last_i))
            )
            take = ca.logic_and(eligible, ca.logic_or(found < 0, q < best))
            found = ca.if_else(take, float(i), found)
            best = ca.if_else(take, q, best)
            row = ca.if_else(take, candidate, row)
        any_found = found >= 0
        picked = ca.if_else(any_found, best, picked)
        last_i = ca.if_else(any_found, found, last_i)
        chosen.append(row)
        used.append(ca.if_else(any_found, 1.0, 0.0))
    return chosen, used


def filtered(
    kernels: KernelSet,
    shared: ca.DM,
    params: ca.DM,
    me: int,
    around: Surroundings,
    nominal: ca.SX,
    last: ca.SX,
    span: ca.SX,
) -> tuple[ca.SX, ca.SX]:
    """Robot ``me``'s filtered command and the filter's status."""
    own = around.poses[me]
    reach_m = params[FilterParam.RANGE]
    keys, rows = [], []
    for i, pose in enumerate(around.poses):
        if i == me:
            continue
        dx, dy = pose[0] - own[0], pose[1] - own[1]
        keys.append((i, dx * dx + dy * dy))
        rows.append(ca.vertcat(pose, around.applied[i], 1.0))
    neighbours, _ = _nearest(keys, rows, ca.SX(reach_m * reach_m), NEIGHBOURS, NEIGHBOUR)
    gaps = [(o, kernels.clearance(own, row, params)) for o, row in enumerate(around.now)]
    pairs = [ca.vertcat(now, then) for now, then in zip(around.now, around.before, strict=True)]
    sensed, used = _nearest(gaps, pairs, ca.SX(reach_m), OBSTACLES, 2 * OBSTACLE)
    now = ca.vertcat(*(row[:OBSTACLE] for row in sensed))
    before = ca.vertcat(*(row[OBSTACLE:] for row in sensed))
    command, status = kernels.filter(
        own,
        nominal,
        last,
        span,
        ca.vertcat(*neighbours),
        now,
        before,
        ca.vertcat(*used),
        around.span,
        shared,
        params,
        heading_of(own),
        ca.vertcat(*(heading_of(row) for row in neighbours)),
    )
    return command, status

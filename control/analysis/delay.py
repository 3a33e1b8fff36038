"""The loop as it runs: commands computed at each control tick from what the follower measured
``delay`` ticks before, and held until the next tick; its frequency response and each
follower's delay margin.

As the engine runs it (``driver.c``; ``Sensing.delay`` counts ticks where the robot has a
rate, steps otherwise), a sampled follower evaluates its law on measurements ``q = delay``
ticks old: its own pose, its leaders' poses and the velocities they drove then, or, without a
delay, its leaders' commands of the same tick. Linearised about a straight run at ``v`` with
every command held over the tick ``T`` (the zero-order hold of the unicycles), and writing
``z = exp(jωT)`` for a disturbance of the leader's turn rate at ω, what is ``q`` ticks old is
``z^(−q)`` times what is now. Each follower's law gives
``û_j = z^(−q) (J_own x̂_j + Σ (J_i x̂_i + V_i û_i))`` with its Jacobians at the nominal run,
and with the plants ``z x̂ = Φ x̂ + Γ û`` the response is one linear solve.

A follower's own loop (its pose through its law, its leaders' motion an input: the graph is
acyclic, so the closed loop is block-triangular) decides its stability alone. Its delay margin
is the longest delay in whole ticks at which that loop's spectral radius stays below 1."""

from dataclasses import dataclass

import casadi as ca
import numpy as np
from numpy.typing import NDArray

from formation.control.analysis.stability import (
    Response,
    _linearised,
    _zero_order_hold,
    law_command,
    nominal,
    response_of,
)
from formation.control.model.formation import Formation, TrailLaw
from formation.control.model.unicycle import unicycle_rhs


@dataclass(frozen=True)
class _Law:
    """A follower's law linearised: its command's Jacobians with respect to its own pose, each
    leader's pose and each leader's velocity."""

    own: NDArray[np.float64]
    poses: tuple[NDArray[np.float64], ...]
    velocities: tuple[NDArray[np.float64], ...]


def _laws(formation: Formation, v: float, poses: NDArray[np.float64]) -> list[_Law]:
    found = []
    for f in formation.followers:
        law = f.law
        if isinstance(law, TrailLaw):
            raise ValueError(f"{f.name}: the delayed analysis takes no trail law yet")
        me = ca.SX.sym("me", 3)
        leaders = [ca.SX.sym(f"leader{k}", 3) for k in range(len(law.leaders))]
        heard = [ca.SX.sym(f"heard{k}", 2) for k in range(len(law.leaders))]
        u = law_command(formation, f, me, leaders, heard)
        inputs = [me, *leaders, *heard]
        jac = ca.Function("law_jacobians", inputs, [ca.jacobian(u, s) for s in inputs])
        at = [poses[formation.index(f.name)]]
        at += [poses[formation.index(n)] for n in law.leaders]
        at += [np.array([v, 0.0])] * len(law.leaders)
        parts = [np.asarray(m, dtype=float) for m in jac(*at)]
        count = len(law.leaders)
        found.append(_Law(parts[0], tuple(parts[1 : 1 + count]), tuple(parts[1 + count :])))
    return found


def _plant(v: float, period: float) -> tuple[NDArray[np.float64], NDArray[np.float64]]:
    """One unicycle at ``[v, 0]`` heading along x, its command held over ``period``."""
    x, u = ca.SX.sym("x", 3), ca.SX.sym("u", 2)
    rhs = unicycle_rhs(x, u)
    f = ca.Function("f", [x, u], [ca.jacobian(rhs, x), ca.jacobian(rhs, u)])
    a, b = (np.asarray(m, dtype=float) for m in f([0.0, 0.0, 0.0], [v, 0.0]))
    return _zero_order_hold(a, b, period)


def delayed_response(
    formation: Formation, v: float, frequency: float, *, period: float, delay: int
) -> Response:
    """The response to the lead robot's turn rate disturbed at ``frequency`` (Hz) while it
    drives straight at ``v``, of the loop ticking every ``period`` s with its measurements
    ``delay`` ticks old (see the module's docstring)."""
    if delay < 0 or not period > 0:
        raise ValueError("delay must not be negative and period must be positive")
    poses = nominal(formation)
    robots = len(formation.names)
    phi, gamma = _plant(v, period)
    z = np.exp(2j * np.pi * frequency * period)
    laws = _laws(formation, v, poses)
    n = 5 * robots
    system = np.zeros((n, n), dtype=complex)
    rhs = np.zeros(n, dtype=complex)

    def xs(i: int) -> slice:
        return slice(3 * i, 3 * i + 3)

    def us(i: int) -> slice:
        return slice(3 * robots + 2 * i, 3 * robots + 2 * i + 2)

    for i in range(robots):
        system[xs(i), xs(i)] = z * np.eye(3) - phi
        system[xs(i), us(i)] = -gamma
    system[us(0), us(0)] = np.eye(2)
    rhs[us(0)] = [0.0, 1.0]
    late = z ** (-delay)
    for j, f in enumerate(formation.followers):
        me, law = j + 1, laws[j]
        row = us(me)
        system[row, us(me)] += np.eye(2)
        system[row, xs(me)] -= late * law.own
        for k, name in enumerate(f.law.leaders):
            i = formation.index(name)
            system[row, xs(i)] -= late * law.poses[k]
            system[row, us(i)] -= late * law.velocities[k]
    solution = np.linalg.solve(system, rhs)
    state, command = solution[: 3 * robots], solution[3 * robots :].reshape(-1, 2)[1:]
    lin = _linearised(formation, v, None)
    shape = (lin.e @ state).reshape(-1, 2)
    return response_of(formation, command, shape, lin.u0, v=v, frequency=frequency, rate=1 / period)


def _own_loop_radius(
    law: _Law, phi: NDArray[np.float64], gamma: NDArray[np.float64], q: int
) -> float:
    """The spectral radius of a follower's own loop, ``x(k+1) = Φ x(k) + Γ J x(k − q)``, in the
    state of its last ``q + 1`` poses."""
    size = 3 * (q + 1)
    a = np.zeros((size, size))
    a[:3, :3] = phi
    a[:3, 3 * q : 3 * q + 3] += gamma @ law.own
    for k in range(q):
        a[3 * (k + 1) : 3 * (k + 2), 3 * k : 3 * k + 3] = np.eye(3)
    return float(np.abs(np.linalg.eigvals(a)).max())


def delay_margins(
    formation: Formation, v: float, *, period: float, longest: float = 5.0
) -> NDArray[np.float64]:
    """Per follower, the longest sensing delay (s, in whole ticks of ``period`` s) at which
    its own loop stays stable: spectral radius below 1 (see the module's
    docstring); ``longest`` (s) where it is still stable there, 0 where not even without
    delay."""
    phi, gamma = _plant(v, period)
    laws = _laws(formation, v, nominal(formation))
    most = max(1, round(longest / period))
    margins = []
    for law in laws:

        def stable(q: int, law: _Law = law) -> bool:
            return _own_loop_radius(law, phi, gamma, q) < 1 - 1e-9

        if not stable(0):
            margins.append(0.0)
            continue
        low, high = 0, 1  # doubled until unstable (margins are short), then bisected
        while high <= most and stable(high):
            low, high = high, 2 * high
        if high > most:
            if stable(most):
                margins.append(most * period)
                continue
            high = most
        while high - low > 1:
            middle = (low + high) // 2
            low, high = (middle, high) if stable(middle) else (low, middle)
        margins.append(low * period)
    return np.array(margins)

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
and with the plants ``z x̂ = Φ x̂ + Γ û`` the response is solved robot by robot
(:mod:`formation.control.analysis.response`).

A follower's own loop (its pose through its law, its leaders' motion an input: the graph is
acyclic, so the closed loop is block-triangular) decides its stability alone. Its delay margin
is the longest delay in whole ticks at which that loop's spectral radius stays below 1."""

import numpy as np
from numpy.typing import NDArray

from formation.control.analysis.response import (
    Law,
    Loop,
    held_plant,
    law_jacobians,
    robot_responses,
)
from formation.control.analysis.stability import Response, _linearised, nominal, response_of
from formation.control.model.formation import Formation


def delayed_response(
    formation: Formation, v: float, frequency: float, *, period: float, delay: int
) -> Response:
    """The response to the lead robot's turn rate disturbed at ``frequency`` (Hz) while it
    drives straight at ``v``, of the loop ticking every ``period`` s with its measurements
    ``delay`` ticks old (see the module's docstring)."""
    if delay < 0 or not period > 0:
        raise ValueError("delay must not be negative and period must be positive")
    lin = _linearised(formation, v, None)
    loop = Loop(period, delay)
    states, commands = robot_responses(formation, v, np.array([frequency]), loop, lin.x0)
    command, shape = commands[0, 1:], (lin.e @ states[0].ravel()).reshape(-1, 2)
    return response_of(formation, command, shape, lin.u0, v=v, frequency=frequency, rate=1 / period)


def _own_loop_radius(
    law: Law, phi: NDArray[np.float64], gamma: NDArray[np.float64], q: int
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
    phi, gamma = held_plant(v, period)
    laws = law_jacobians(formation, v, nominal(formation))
    most = max(1, round(longest / period))
    margins = []
    for law in laws:

        def stable(q: int, law: Law = law) -> bool:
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

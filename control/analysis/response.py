"""The linearised loop's frequency response, robot by robot: continuous, or sampled with the
commands held over a tick and the measurements ``delay`` ticks old.

The formation graph is acyclic, so each follower's response follows from its leaders' alone:
with its law's Jacobians ``J`` (own pose, leaders' poses) and ``V`` (leaders' velocities) at
the straight run, its pose ``x`` and command ``u`` solve, at each frequency,

    (s − A) x − B u = 0,      u − λ J_own x = λ Σ (J_i x_i + V_i u_i)

with ``s = jω``, ``(A, B)`` the unicycle and ``λ = 1`` in continuous time, or ``s = z =
exp(jωT)``, ``(A, B)`` its zero-order hold over ``T`` and ``λ = z^(−q)`` sampled. One 5 × 5
solve per robot and frequency, leaders first: unlike one solve of the whole loop, whose
deep followers' commands are differences of their ancestors' large terms, the relative error
does not grow down a chain (a 40-link chain's gains were rounding, some negative, before)."""

import functools
from dataclasses import dataclass

import casadi as ca
import numpy as np
from numpy.typing import NDArray

from formation.control.laws.ll import ll_control
from formation.control.laws.lpsi import Frame, lpsi_control
from formation.control.model.formation import Follower, Formation, LLaw, LPsiLaw, TrailLaw
from formation.control.model.unicycle import unicycle_rhs


def law_command(
    formation: Formation,
    follower: Follower,
    pose: ca.SX,
    leaders: list[ca.SX],
    velocities: list[ca.SX],
    frame: Frame | None = None,
) -> ca.SX:
    """``follower``'s command by its law alone (no saturation, switching or guards): l–ψ on
    its leader (a trail law's in its ``frame``), or l–l on both."""
    law = follower.law
    params = ca.SX(ca.DM([formation.d, *follower.gains]))
    desired = ca.SX(ca.DM(law.desired))
    if isinstance(law, LPsiLaw):
        return lpsi_control(pose, leaders[0], velocities[0], desired, params, None, frame)
    if isinstance(law, LLaw):
        u, _ = ll_control(
            pose, leaders[0], velocities[0], leaders[1], velocities[1], desired, params
        )
        return u
    raise ValueError(f"{follower.name}: the analysis takes l–ψ and l–l laws, not {law.kind}")


def zero_order_hold(
    a: NDArray[np.float64], b: NDArray[np.float64], period: float
) -> tuple[NDArray[np.float64], NDArray[np.float64]]:
    """``(Φ, Γ)`` of ``ẋ = a x + b u`` with ``u`` held over ``period``: the blocks of the
    exponential of ``[[a, b], [0, 0]] period``, by its series (the unicycle's linearisation
    about a straight line is nilpotent, so the series ends; 30 terms otherwise)."""
    n, m = b.shape
    block = np.zeros((n + m, n + m))
    block[:n, :n], block[:n, n:] = a * period, b * period
    total, term = np.eye(n + m), np.eye(n + m)
    for k in range(1, 30):
        term = term @ block / k
        if not term.any():
            break
        total = total + term
    return total[:n, :n], total[:n, n:]


@dataclass(frozen=True)
class Law:
    """A follower's law linearised: its command's Jacobians with respect to its own pose, each
    leader's pose and each leader's velocity."""

    own: NDArray[np.float64]
    poses: tuple[NDArray[np.float64], ...]
    velocities: tuple[NDArray[np.float64], ...]


@dataclass(frozen=True)
class Loop:
    """How the loop runs: in continuous time (``period`` None), or every ``period`` s with
    each command held until the next tick and measured ``delay`` ticks late."""

    period: float | None = None
    delay: int = 0

    def __post_init__(self) -> None:
        if self.delay < 0 or (self.period is not None and not self.period > 0):
            raise ValueError("delay must not be negative and period must be positive")
        if self.delay and self.period is None:
            raise ValueError("a delay needs a period")

    @property
    def nyquist(self) -> float | None:
        """Hz: the highest frequency the sampled loop can tell apart (None: continuous)."""
        return None if self.period is None else 0.5 / self.period


def law_jacobians(formation: Formation, v: float, poses: NDArray[np.float64]) -> list[Law]:
    """Each follower's :class:`Law` at ``poses`` ``(R, 3)``, every leader driving ``[v, 0]``
    (kept for the next call at the same poses: ``formation analyze`` asks three times)."""
    at = np.asarray(poses, dtype=float).reshape(-1, 3)
    return list(_laws_at(formation, v, at.tobytes()))


@functools.lru_cache(maxsize=2)
def _laws_at(formation: Formation, v: float, raw: bytes) -> tuple[Law, ...]:
    poses = np.frombuffer(raw, dtype=float).reshape(-1, 3)
    found = []
    for f in formation.followers:
        law = f.law
        if isinstance(law, TrailLaw):
            raise ValueError(f"{f.name}: the sampled and delayed analyses take no trail law yet")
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
        found.append(Law(parts[0], tuple(parts[1 : 1 + count]), tuple(parts[1 + count :])))
    return tuple(found)


def unicycle_linear(v: float) -> tuple[NDArray[np.float64], NDArray[np.float64]]:
    """``(A, B)`` of one unicycle at ``[v, 0]`` heading along x."""
    x, u = ca.SX.sym("x", 3), ca.SX.sym("u", 2)
    rhs = unicycle_rhs(x, u)
    f = ca.Function("f", [x, u], [ca.jacobian(rhs, x), ca.jacobian(rhs, u)])
    a, b = (np.asarray(m, dtype=float) for m in f([0.0, 0.0, 0.0], [v, 0.0]))
    return a, b


def held_plant(v: float, period: float) -> tuple[NDArray[np.float64], NDArray[np.float64]]:
    """``(Φ, Γ)`` of one unicycle at ``[v, 0]`` heading along x, its command held over
    ``period``."""
    return zero_order_hold(*unicycle_linear(v), period)


def robot_responses(
    formation: Formation,
    v: float,
    frequencies: NDArray[np.float64],
    loop: Loop,
    poses: NDArray[np.float64],
) -> tuple[NDArray[np.complex128], NDArray[np.complex128]]:
    """Every robot's pose ``(K, R, 3)`` and command ``(K, R, 2)`` per unit leader turn rate
    at each of ``frequencies`` (Hz, K of them), linearised about ``poses`` (the straight run;
    see the module's docstring)."""
    omega = 2 * np.pi * np.asarray(frequencies, dtype=float)
    robots = len(formation.names)
    poses = np.asarray(poses, dtype=float).ravel()[: 3 * robots].reshape(-1, 3)
    if loop.period is None:
        a, b = unicycle_linear(v)
        s = 1j * omega
        late = np.ones_like(s)
    else:
        a, b = held_plant(v, loop.period)
        s = np.exp(1j * omega * loop.period)
        late = s ** (-loop.delay)
    laws = law_jacobians(formation, v, poses)
    count = len(s)
    states = np.zeros((count, robots, 3), dtype=complex)
    commands = np.zeros((count, robots, 2), dtype=complex)
    pencil = s[:, None, None] * np.eye(3) - a
    commands[:, 0] = [0.0, 1.0]
    states[:, 0] = np.linalg.solve(pencil, (b @ commands[:, 0].T).T[..., None])[..., 0]
    system = np.zeros((count, 5, 5), dtype=complex)
    system[:, :3, :3], system[:, :3, 3:], system[:, 3:, 3:] = pencil, -b, np.eye(2)
    for j in formation.order:
        f, law, me = formation.followers[j], laws[j], j + 1
        heard = np.zeros((count, 2), dtype=complex)
        for k, name in enumerate(f.law.leaders):
            i = formation.index(name)
            heard += states[:, i] @ law.poses[k].T + commands[:, i] @ law.velocities[k].T
        system[:, 3:, :3] = -late[:, None, None] * law.own
        rhs = np.zeros((count, 5), dtype=complex)
        rhs[:, 3:] = late[:, None] * heard
        solution = np.linalg.solve(system, rhs[..., None])[..., 0]
        states[:, me], commands[:, me] = solution[:, :3], solution[:, 3:]
    return states, commands

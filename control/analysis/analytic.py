"""Closed-form predictions of the paper's propositions, for checking rollouts.

With a follower's shape held at ``(l, ψ)`` by the l–ψ law, its heading obeys the zero dynamics
of eq. (3). Writing ``δ = θ_L − θ_F`` and the leader's velocities ``(K1, K2)``::

    d θ̇_F = K1 sin δ + l K2 cos(δ + ψ) = d β1 cos(δ + ψ − β2)
    β1 = hypot(l K2 − K1 sin ψ, K1 cos ψ) / d,  β2 = atan2(K1 cos ψ, l K2 − K1 sin ψ)

so ``δ̇ = K2 − β1 cos(δ + ψ − β2)``. Its equilibria are ``δ + ψ − β2 = ±arccos(K2/β1)``; the
slope ``β1 sin(δ + ψ − β2)`` is negative, hence the equilibrium stable, only for the minus sign
(the printed Proposition 1 has ``+ K1 sin ψ`` in β1, β2 and takes the other root).
"""

import math

import numpy as np
from numpy.typing import ArrayLike, NDArray


def _betas(v: float, w: float, l: float, psi: float, d: float) -> tuple[float, float]:
    a = (l * w - v * math.sin(psi)) / d
    b = v * math.cos(psi) / d
    return math.hypot(a, b), math.atan2(b, a)


def lpsi_circle_equilibrium(v: float, w: float, l: float, psi: float, d: float) -> float:
    """The stable offset ``δ_e = θ_L − θ_F`` (rad, in (−π, π]) of an l–ψ follower holding
    ``(l, ψ)`` behind a leader on a circle with ``v`` (m/s) and ``ω = w`` (rad/s): Proposition 1,
    corrected. Raises ValueError when the follower cannot settle (β1 ≤ |K2|)."""
    beta1, beta2 = _betas(v, w, l, psi, d)
    if not beta1 > abs(w):
        raise ValueError(f"no equilibrium heading: beta1 = {beta1:.6g} <= |w| = {abs(w):.6g}")
    delta = beta2 - psi - math.acos(w / beta1)
    return math.atan2(math.sin(delta), math.cos(delta))


def lpsi_circle_offset(
    t: ArrayLike, delta0: float, v: float, w: float, l: float, psi: float, d: float
) -> NDArray[np.float64]:
    """``δ(t) = θ_L − θ_F`` (wrapped) from ``δ(0) = delta0``, the follower's shape held at
    ``(l, ψ)``: the closed form of Remark 1. With ``x = δ + ψ − β2``, ``u = tan(x/2)`` and
    ``k = sqrt((β1 − K2)/(β1 + K2))``, ``(u + k)/(u − k) = C0 exp(−sqrt(β1² − K2²) t)``."""
    beta1, beta2 = _betas(v, w, l, psi, d)
    if not beta1 > abs(w):
        raise ValueError(f"no equilibrium heading: beta1 = {beta1:.6g} <= |w| = {abs(w):.6g}")
    k = math.sqrt((beta1 - w) / (beta1 + w))
    rate = math.sqrt(beta1**2 - w**2)
    x0 = delta0 + psi - beta2
    # (u + k)/(u - k) with u = tan(x0/2), written with sines and cosines to allow x0 = ±π.
    c0 = (math.sin(x0 / 2) + k * math.cos(x0 / 2)) / (math.sin(x0 / 2) - k * math.cos(x0 / 2))
    e = c0 * np.exp(-rate * np.asarray(t, dtype=float))
    x = 2 * np.arctan2(-k * (1 + e), 1 - e)
    delta = x - psi + beta2
    wrapped: NDArray[np.float64] = np.arctan2(np.sin(delta), np.cos(delta))
    return wrapped


def line_heading(
    t: ArrayLike, theta_leader: float, theta0: float, v: float, d: float
) -> NDArray[np.float64]:
    """Heading (wrapped) of a follower behind a leader on a straight line with heading
    ``theta_leader`` and speed ``v``, from ``theta0``: Corollary 2 (l–ψ) and Proposition 3
    (l–l, both leaders parallel at speed ``v``): ``θ̇ = (v/d) sin(θ_L − θ)``, so
    ``tan((θ − θ_L)/2) = tan((θ0 − θ_L)/2) exp(−v t / d)``."""
    delta0 = math.atan2(math.sin(theta0 - theta_leader), math.cos(theta0 - theta_leader))
    decay = np.exp(-v * np.asarray(t, dtype=float) / d)
    theta = theta_leader + 2 * np.arctan(math.tan(delta0 / 2) * decay)
    wrapped: NDArray[np.float64] = np.arctan2(np.sin(theta), np.cos(theta))
    return wrapped

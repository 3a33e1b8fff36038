"""Collocation on [0, 1]: the points, the Lagrange basis and the coefficients of a direct
collocation transcription (derivatives at the points, continuity at τ = 1, quadrature)."""

import functools
from dataclasses import dataclass

import casadi as ca
import numpy as np
from numpy.typing import ArrayLike, NDArray


def lagrange_basis(nodes: ArrayLike, tau: ArrayLike) -> NDArray[np.float64]:
    """Lagrange basis polynomials of ``nodes`` (n,) evaluated at ``tau`` (m,): shape (m, n)."""
    x = np.ascontiguousarray(nodes, dtype=float).ravel()
    t = np.asarray(tau, dtype=float)
    exponents, coefficients = _basis_coefficients(x.tobytes())
    basis: NDArray[np.float64] = t.reshape(-1, 1) ** exponents @ coefficients
    return basis


@functools.cache
def _basis_coefficients(nodes: bytes) -> tuple[NDArray[np.int64], NDArray[np.float64]]:
    """The powers, highest first, and ``(n, n)``: column ``j`` their coefficients in the
    Lagrange basis polynomial that is 1 at the ``j``-th of ``nodes`` (float64 bytes) and 0 at
    the others."""
    x = np.frombuffer(nodes, dtype=float)
    return np.arange(x.size - 1, -1, -1), np.asarray(np.linalg.inv(np.vander(x, x.size)))


@dataclass(frozen=True)
class Collocation:
    """``tau`` = [0, τ1..τd]; ``derivative[j, r]`` = L_j'(τ_r) for the state polynomial through
    ``tau``; ``end[j]`` = L_j(1); ``weights[j]`` = ∫₀¹ L_j (quadrature at the points)."""

    tau: NDArray[np.float64]
    derivative: NDArray[np.float64]
    end: NDArray[np.float64]
    weights: NDArray[np.float64]

    @property
    def degree(self) -> int:
        return len(self.tau) - 1

    @property
    def integral(self) -> NDArray[np.float64]:
        """``A`` (d, d) with ``x(τ_j) = x(0) + h Σ_l A[j, l] ẋ(τ_l)`` for the state polynomial
        of an interval of length ``h``: the collocation equations ``h ẋ(τ_j) = Σ_r
        derivative[r, j] x(τ_r)`` solved for the points (the columns of ``derivative`` sum
        to zero, as a constant's slope is zero)."""
        return np.asarray(np.linalg.inv(self.derivative[1:, 1:].T), dtype=np.float64)

    @classmethod
    def of(cls, degree: int, points: str) -> "Collocation":
        tau = np.array([0.0, *ca.collocation_points(degree, points)])
        n = degree + 1
        derivative = np.zeros((n, n))
        end = np.zeros(n)
        weights = np.zeros(n)
        for j in range(n):
            others = np.delete(tau, j)
            poly = np.poly1d(np.poly(others) / np.prod(tau[j] - others))
            end[j] = poly(1.0)
            derivative[j] = np.polyder(poly)(tau)
            weights[j] = np.polyint(poly)(1.0)
        return cls(tau, derivative, end, weights)

"""An independent NumPy transcription of the paper's equations as printed (eqs. 2, 3, 6, 7),
used to check the CasADi laws. Poses are [x, y, θ]; distances run from a leader's axle centre
to the follower's castor."""

import numpy as np


def shape(follower, leader, d):
    """(l, ψ, γ) with γ = θ_L + ψ − θ_F, eq. (2)'s notation."""
    cx = follower[0] + d * np.cos(follower[2])
    cy = follower[1] + d * np.sin(follower[2])
    dx, dy = cx - leader[0], cy - leader[1]
    psi = np.arctan2(dy, dx) - leader[2]
    psi = np.arctan2(np.sin(psi), np.cos(psi))
    return np.hypot(dx, dy), psi, leader[2] + psi - follower[2]


def eq2_rates(l, psi, gamma, v1, w1, v2, w2, d):
    """(l̇, ψ̇) of eq. (2)."""
    l_dot = v2 * np.cos(gamma) - v1 * np.cos(psi) + d * w2 * np.sin(gamma)
    psi_dot = (v1 * np.sin(psi) - v2 * np.sin(gamma) + d * w2 * np.cos(gamma) - l * w1) / l
    return l_dot, psi_dot


def lpsi_paper(follower, leader, v1, w1, l_d, psi_d, d, a1, a2):
    """[v, ω] of eq. (3), with its 1/cos γ."""
    l, psi, g = shape(follower, leader, d)
    rho = (a1 * (l_d - l) + v1 * np.cos(psi)) / np.cos(g)
    e_psi = np.arctan2(np.sin(psi_d - psi), np.cos(psi_d - psi))
    w = np.cos(g) / d * (a2 * l * e_psi - v1 * np.sin(psi) + l * w1 + rho * np.sin(g))
    v = rho - d * w * np.tan(g)
    return np.array([v, w])


def ll_paper(follower, leader1, vel1, leader2, vel2, l1_d, l2_d, d, a1, a2):
    """[v, ω] of eq. (7), with its 1/cos γ1."""
    l1, psi1, g1 = shape(follower, leader1, d)
    l2, psi2, g2 = shape(follower, leader2, d)
    v1, v2 = vel1[0], vel2[0]
    w = (
        a1 * (l1_d - l1) * np.cos(g2)
        + v1 * np.cos(psi1) * np.cos(g2)
        - a2 * (l2_d - l2) * np.cos(g1)
        - v2 * np.cos(psi2) * np.cos(g1)
    ) / (d * np.sin(g1 - g2))
    v = (a1 * (l1_d - l1) + v1 * np.cos(psi1) - d * w * np.sin(g1)) / np.cos(g1)
    return np.array([v, w])

"""Direct-summation softened gravity: the reference for the tree, and the method for small N.

a_i = -G sum_{j != i} m_j F_ij r_ij,  phi_i = -G sum_{j != i} m_j P_ij with the pair factors
F_ij = (F(r, h_i) + F(r, h_j)) / 2 and P_ij likewise (hybrid.kernels.pair_force_factor,
pair_potential_factor). O(N^2); each prange iteration writes only its own i.
"""
from __future__ import annotations

import math

import numba as nb
import numpy as np

from hybrid.kernels import pair_force_factor, pair_potential_factor

__all__ = ["direct_gravity"]


@nb.njit(cache=True, parallel=True)
def _direct(pos, mass, h, kid, acc, pot):
    n = pos.shape[0]
    for i in nb.prange(n):
        ax = ay = az = 0.0
        p = 0.0
        for j in range(n):
            if j == i:
                continue
            dx = pos[i, 0] - pos[j, 0]
            dy = pos[i, 1] - pos[j, 1]
            dz = pos[i, 2] - pos[j, 2]
            r = math.sqrt(dx * dx + dy * dy + dz * dz)
            f = mass[j] * pair_force_factor(r, h[i], h[j], kid)
            ax -= f * dx
            ay -= f * dy
            az -= f * dz
            p -= mass[j] * pair_potential_factor(r, h[i], h[j], kid)
        acc[i, 0] = ax
        acc[i, 1] = ay
        acc[i, 2] = az
        pot[i] = p


def direct_gravity(pos, mass, h, kid: int, G: float = 1.0):
    """Softened accelerations (N, 3) and potentials (N,) by direct summation."""
    n = pos.shape[0]
    acc, pot = np.zeros((n, 3)), np.zeros(n)
    _direct(np.ascontiguousarray(pos, np.float64), np.ascontiguousarray(mass, np.float64),
            np.ascontiguousarray(h, np.float64), int(kid), acc, pot)
    return G * acc, G * pot

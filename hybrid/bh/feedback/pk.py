"""accretion.model = "PK", particle kernels (Seitanakis 2019, eq. 2.17; balAV3.f's "PK
Model Term"): every particle whose own kernel contains the BH (d_i < 2 h_i) is heated by

    du_fb,i/dt = Edot_fb W(d_i, h_i) / rho_BH,    rho_BH = sum_j m_j W(d_j, h_j),

the same set and the same sum as the gas state at the BH (hybrid.bh.rates), so
sum_i m_i du_fb,i/dt = Edot_fb. n_fb counts the particles whose kernel contains the BH
(balAV3.f's ``myicount``).
"""
from __future__ import annotations

import math

import numba as nb

from hybrid.kernels import kernel_w

NAME = "PK"
REFERENCE = "Seitanakis 2019, eq. 2.17 (PK: the particles' own kernels containing the BH)"
ACTIVE = True


@nb.njit(cache=True)
def _weights(d2, h, kid, w):
    n = 0
    for i in range(d2.shape[0]):
        hi = h[i]
        if d2[i] < 4.0 * hi * hi:
            w[i] = kernel_w(math.sqrt(d2[i]), hi, kid)
            n += 1
        else:
            w[i] = 0.0
    return n


def weights(d2, h, mass, settings, kid, w) -> int:
    """Each particle's unnormalised weight W(d_i, h_i) into w (0 outside its kernel);
    returns the number of particles in the set."""
    return int(_weights(d2, h, kid, w))


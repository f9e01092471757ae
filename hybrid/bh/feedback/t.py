"""accretion.model = "T", top hat (Seitanakis 2019, eq. 2.18; balAV3.f "T Model Term"):
every particle within R_fb = accretion.r_fb of the BH gets the same heating per unit mass,

    du_fb,i/dt = Edot_fb / M_enc,    M_enc = sum_{d_j < R_fb} m_j,

so sum_i m_i du_fb,i/dt = Edot_fb. balAV3.f sums M_enc over d_j <= R_fb but heats only
d_i < R_fb (a particle exactly at R_fb would be counted and not heated); here both use
d < R_fb, so the sum rule holds for every set. n_fb counts the particles within R_fb, also
while Edot_fb = 0 (``myicount``).
"""
from __future__ import annotations

import numba as nb

NAME = "T"
REFERENCE = "Seitanakis 2019, eq. 2.18 (T: uniform per unit mass within R_fb)"
ACTIVE = True


@nb.njit(cache=True)
def _weights(d2, r_fb, w):
    r2 = r_fb * r_fb
    n = 0
    for i in range(d2.shape[0]):
        if d2[i] < r2:
            w[i] = 1.0
            n += 1
        else:
            w[i] = 0.0
    return n


def weights(d2, h, mass, settings, kid, w) -> int:
    """1 into w within R_fb (0 beyond); returns the number within R_fb."""
    return int(_weights(d2, settings.r_fb, w))

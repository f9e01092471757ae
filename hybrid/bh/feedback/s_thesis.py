"""accretion.model = "S_thesis", the S model as the thesis's Fortran computes it (Seitanakis
2019, appendix, balAV3.f "S Model Term"; the figures of its chapter 4 come from it):

    du_fb,i/dt = Edot_fb [W(d_i, R_fb/2) / h_i^3] / sum_j m_j W(d_j, R_fb/2) / h_j^3,

over the particles within R_fb, i.e. eq. 2.19's weights divided by each particle's own h^3
(balAV3.f multiplies the table value at d / (R_fb/2) by ``invh3`` = 1/h_i^3 in both the sum
``rhoRfb`` and the term), normalised over the same set: sum_i m_i du_fb,i/dt = Edot_fb
still. Per unit mass a particle gets ~rho_i / <rho> times what "S" gives it (h^-3 ~ rho / m
at a fixed neighbour number), normalised over the set, so S_thesis leans towards the dense
gas; in practice the kernel's fall-off over R_fb dominates (the weights span ~1e12 from the
centre to the edge): on the thesis scene (N = 1000, PK run's state at t = 8, 46 particles
within R_fb) the denser half of the heated gas receives 4.6% of Edot_fb with S_thesis and
1.8% with S, and the heating-weighted mean density is 5.7e-3 against 4.8e-3 (measured
2026-12-17 by applying both models to that snapshot). n_fb counts the particles within
R_fb, also while Edot_fb = 0 (``myicount``).
"""
from __future__ import annotations

import math

import numba as nb

from hybrid.kernels import kernel_w

NAME = "S_thesis"
REFERENCE = ("Seitanakis 2019, eq. 2.19 as in its appendix's balAV3.f (S model: weights "
             "W(d_i, R_fb/2) / h_i^3)")
ACTIVE = True


@nb.njit(cache=True)
def _weights(d2, h, r_fb, kid, w):
    half = 0.5 * r_fb
    r2 = r_fb * r_fb
    n = 0
    for i in range(d2.shape[0]):
        if d2[i] < r2:
            hi = h[i]
            w[i] = kernel_w(math.sqrt(d2[i]), half, kid) / (hi * hi * hi)
            n += 1
        else:
            w[i] = 0.0
    return n


def weights(d2, h, mass, settings, kid, w) -> int:
    """W(d_i, R_fb/2) / h_i^3 into w (0 beyond R_fb); returns the number within R_fb."""
    return int(_weights(d2, h, settings.r_fb, kid, w))

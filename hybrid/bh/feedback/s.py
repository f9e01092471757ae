"""accretion.model = "S", spline over a fixed feedback radius (Seitanakis 2019, eq. 2.19,
with the support the text describes; Liu et al. 2016, MNRAS 458, 1402, sec. 2.3): every
particle within R_fb = accretion.r_fb of the BH is heated by

    du_fb,i/dt = Edot_fb W(d_i, R_fb/2) / sum_j m_j W(d_j, R_fb/2),

one kernel of support R_fb centred on the BH, normalised over the same set, so
sum_i m_i du_fb,i/dt = Edot_fb. n_fb counts the particles within R_fb, also while
Edot_fb = 0 (the thesis's ``myicount``). The thesis's Fortran weights each particle by its
own h as well: that is model "S_thesis" (hybrid.bh.feedback.s_thesis).
"""
from __future__ import annotations

import math

import numba as nb

from hybrid.kernels import kernel_w

NAME = "S"
REFERENCE = ("Seitanakis 2019, eq. 2.19 (S: a kernel of support R_fb on the BH; Liu et al. "
             "2016, MNRAS 458, 1402)")
ACTIVE = True


@nb.njit(cache=True)
def _weights(d2, r_fb, kid, w):
    half = 0.5 * r_fb
    r2 = r_fb * r_fb
    n = 0
    for i in range(d2.shape[0]):
        if d2[i] < r2:
            w[i] = kernel_w(math.sqrt(d2[i]), half, kid)
            n += 1
        else:
            w[i] = 0.0
    return n


def weights(d2, h, mass, settings, kid, w) -> int:
    """W(d_i, R_fb/2) into w (0 beyond R_fb); returns the number within R_fb."""
    return int(_weights(d2, settings.r_fb, kid, w))

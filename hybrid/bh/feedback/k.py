"""accretion.model = "K", the BH's own kernel (Liu, Di Matteo & Feng 2016, MNRAS 458, 1402,
sec. 2.3, "kernel" feedback; the thesis's sec. 2.4 describes it and implements PK instead):
the BH carries a kernel of smoothing length h_BH that holds its k nearest gas particles
(k = accretion.k_neighbours, or sph.n_neighbours when that is 0), and each is heated by

    du_fb,i/dt = Edot_fb W(d_i, h_BH) / sum_j m_j W(d_j, h_BH),

a "fixed mass" scheme: the heated mass stays ~k m however the gas around the BH thins out.
2 h_BH is set halfway between the k-th and (k+1)-th nearest distances, so exactly k
particles lie inside it and each has W > 0; with k or fewer particles in all, every one is
inside (2 h_BH = twice the farthest). sum_i m_i du_fb,i/dt = Edot_fb; n_fb = k.
"""
from __future__ import annotations

import math

import numba as nb
import numpy as np

from hybrid.kernels import kernel_w

NAME = "K"
REFERENCE = ("Liu, Di Matteo & Feng 2016, MNRAS 458, 1402, sec. 2.3 (K: the BH's own "
             "kernel over its k nearest neighbours)")
ACTIVE = True


@nb.njit(cache=True)
def _weights(d2, h_bh, kid, w):
    n = 0
    support2 = 4.0 * h_bh * h_bh
    for i in range(d2.shape[0]):
        w[i] = kernel_w(math.sqrt(d2[i]), h_bh, kid)
        n += d2[i] < support2
    return n


def bh_smoothing_length(d2: np.ndarray, k: int) -> float:
    """h_BH whose kernel (support 2 h_BH) holds the k particles nearest the BH."""
    n = d2.shape[0]
    if n > k:
        part = np.partition(d2, (k - 1, k))
        support = 0.5 * (math.sqrt(part[k - 1]) + math.sqrt(part[k]))
    else:
        support = 2.0 * math.sqrt(float(d2.max()))
    if not support > 0.0:   # every particle on the BH: any kernel holds them
        support = 1.0
    return 0.5 * support


def weights(d2, h, mass, settings, kid, w) -> int:
    """W(d_i, h_BH) into w (0 outside the BH's kernel); returns the number inside."""
    h_bh = bh_smoothing_length(d2, settings.k_neighbours)
    return int(_weights(d2, h_bh, kid, w))

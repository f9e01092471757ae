"""SPH smoothing kernels with compact support 2h (StarSmasher / thesis convention).

With q = r / h in [0, 2], W(r, h) = sigma / h^3 w(q/2) where w is written on the unit support.
Two kernels share one interface, chosen by ``KERNEL_IDS[name]`` (an integer argument, not a
global, so numba compiles one function for both):

* 0, Wendland C4 (Wendland 1995; Dehnen & Aly 2012, Table 1):
  w(s) = (1 - s)^6 (1 + 6 s + 35/3 s^2), sigma = 495 / (32 pi) on support H = 2h;
* 1, cubic spline M4 (Monaghan & Lattanzio 1985):
  w(s) = 1 - 6 s^2 + 6 s^3 (s < 1/2), 2 (1 - s)^3 (s < 1), sigma = 8 / pi on support H = 2h.

Functions return W [1/length^3], dW/dr (divide by r for the gradient's radial factor) and
dW/dh (for the grad-h terms, Springel & Hernquist 2002 eq. 6). The gravitational softening
kernel consistent with each W (Price & Monaghan 2007) is derived in hybrid.gravity.
"""
from __future__ import annotations

import math

import numba as nb
import numpy as np

__all__ = ["KERNEL_IDS", "kernel_w", "kernel_dwdr", "kernel_w_dwdr_dwdh", "w_unit",
           "dw_unit", "kernel_w_np"]

KERNEL_IDS = {"wendland_c4": 0, "cubic_spline": 1}

_SIGMA_WC4 = 495.0 / (32.0 * math.pi)
_SIGMA_M4 = 8.0 / math.pi


@nb.njit(cache=True, inline="always")
def w_unit(s: float, kid: int) -> float:
    """Normalised kernel on unit support: W = w_unit(r / H) / H^3, H = 2h."""
    if s >= 1.0:
        return 0.0
    if kid == 0:
        t = 1.0 - s
        t2 = t * t
        return _SIGMA_WC4 * t2 * t2 * t2 * (1.0 + 6.0 * s + 35.0 / 3.0 * s * s)
    if s < 0.5:
        return _SIGMA_M4 * (1.0 - 6.0 * s * s + 6.0 * s * s * s)
    t = 1.0 - s
    return _SIGMA_M4 * 2.0 * t * t * t


@nb.njit(cache=True, inline="always")
def dw_unit(s: float, kid: int) -> float:
    """d w_unit / d s."""
    if s >= 1.0:
        return 0.0
    if kid == 0:
        t = 1.0 - s
        t2 = t * t
        t5 = t2 * t2 * t
        # d/ds [(1-s)^6 (1 + 6s + 35/3 s^2)] = -56/3 s (1-s)^5 (1 + 5 s)
        return _SIGMA_WC4 * (-56.0 / 3.0) * s * t5 * (1.0 + 5.0 * s)
    if s < 0.5:
        return _SIGMA_M4 * (-12.0 * s + 18.0 * s * s)
    t = 1.0 - s
    return _SIGMA_M4 * (-6.0 * t * t)


@nb.njit(cache=True, inline="always")
def kernel_w(r: float, h: float, kid: int) -> float:
    """W(r, h), support 2h [1/length^3]."""
    big_h = 2.0 * h
    return w_unit(r / big_h, kid) / (big_h * big_h * big_h)


@nb.njit(cache=True, inline="always")
def kernel_dwdr(r: float, h: float, kid: int) -> float:
    """dW/dr (r, h)."""
    big_h = 2.0 * h
    return dw_unit(r / big_h, kid) / (big_h * big_h * big_h * big_h)


@nb.njit(cache=True, inline="always")
def kernel_w_dwdr_dwdh(r: float, h: float, kid: int):
    """(W, dW/dr, dW/dh) at (r, h); dW/dh = -(3 W + r dW/dr) / h."""
    big_h = 2.0 * h
    s = r / big_h
    inv_h3 = 1.0 / (big_h * big_h * big_h)
    w = w_unit(s, kid) * inv_h3
    dwdr = dw_unit(s, kid) * inv_h3 / big_h
    return w, dwdr, -(3.0 * w + r * dwdr) / h


@nb.njit(cache=True)
def kernel_w_np(r, h, kid):
    """W(r_k, h) over an array of radii (set-ups and analysis, not the hot loops)."""
    out = np.empty(r.shape[0])
    for k in range(r.shape[0]):
        out[k] = kernel_w(r[k], h, kid)
    return out

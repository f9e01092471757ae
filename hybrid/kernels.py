"""The smoothing kernel and its gravitational counterpart: the SPH kernels W and the
softened gravity of a mass spread by W (Price & Monaghan 2007, sec. 2).

Support 2h (StarSmasher / thesis convention). With s = r / H on the unit support H = 2h,
W(r, h) = w(s) / H^3. Two kernels share one interface, chosen by ``KERNEL_IDS[name]`` (an
integer argument, not a global, so numba compiles one function for both):

* 0, Wendland C4 (Wendland 1995; Dehnen & Aly 2012, Table 1):
  w(s) = (1 - s)^6 (1 + 6 s + 35/3 s^2), sigma = 495 / (32 pi) on support H = 2h;
* 1, cubic spline M4 (Monaghan & Lattanzio 1985):
  w(s) = 1 - 6 s^2 + 6 s^3 (s < 1/2), 2 (1 - s)^3 (s < 1), sigma = 8 / pi on support H = 2h.

The kernel functions return W [1/length^3], dW/dr (divide by r for the gradient's radial
factor) and dW/dh (for the grad-h terms, Springel & Hernquist 2002 eq. 6).

Softening: a particle is a mass m spread as m W(r, h). The enclosed mass fraction and the
potential are

    f(s) = 4 pi int_0^s w(t) t^2 dt,                   a(r) = -G m f(s) r_vec / r^3,
    g(s) = f(s) / s + 4 pi int_s^1 w(t) t dt,          phi(r) = -G m g(s) / H,

with f = 1 and g = 1/s (Newtonian) for s >= 1; the polynomials below are those integrals
done exactly for the two kernels (checked against quadrature in tests/unit/test_kernels.py).
A pair i, j uses the mean of the two particles' kernels, phi_ij = (phi(r, h_i) +
phi(r, h_j)) / 2 (``pair_force_factor``, ``pair_potential_factor``), so forces are
antisymmetric (Price & Monaghan 2007 eq. 13). Point masses are softened the same way with
their softening length as h.

Both sph/ (the density pass's softening grad-h term) and gravity/ import this module; it
imports nothing of hybrid.
"""
from __future__ import annotations

import math

import numba as nb
import numpy as np

__all__ = ["KERNEL_IDS", "MIN_NEIGHBOURS", "kernel_w", "kernel_dwdr", "kernel_w_dwdr_dwdh", "w_unit",
           "dw_unit", "kernel_w_np", "force_factor", "potential_factor", "dphi_dh",
           "dphi_dh_unit",
           "pair_force_factor", "pair_potential_factor", "softened_factors"]

KERNEL_IDS = {"wendland_c4": 0, "cubic_spline": 1}

_SIGMA_WC4 = 495.0 / (32.0 * math.pi)
_SIGMA_M4 = 8.0 / math.pi

# The fewest neighbours a kernel can be asked for: a particle's own term m W(0, h) =
# m sigma / H^3 alone exceeds the density n m / (4 pi / 3 H^3) that n neighbours inside
# H = 2h stand for when n <= 4 pi sigma / 3, so no h solves the density-h relation
# (20.6 for Wendland C4, 10.7 for the cubic spline; the shipped 128 and 58 are far above).
MIN_NEIGHBOURS = {"wendland_c4": 4.0 * math.pi / 3.0 * _SIGMA_WC4,
                  "cubic_spline": 4.0 * math.pi / 3.0 * _SIGMA_M4}


@nb.njit(cache=True, inline="always")
def w_unit(s: float, kid: int) -> float:
    """Normalised kernel on unit support: W = w_unit(r / H) / H^3, H = 2h.

    Branch-free (0 for s >= 1 through max(1 - s, 0); the cubic spline as
    2 [(1 - s)_+^3 - 4 (1/2 - s)_+^3], Monaghan 1992 eq. 2.6's two pieces in one): a
    neighbour loop's s falls on either side of 1/2 and 1 at random, and the mispredicted
    branches cost more than the arithmetic (the density pass's h solution, Sedov 97k)."""
    if kid == 0:
        t = max(1.0 - s, 0.0)
        t2 = t * t
        return _SIGMA_WC4 * t2 * t2 * t2 * (1.0 + 6.0 * s + 35.0 / 3.0 * s * s)
    a = max(1.0 - s, 0.0)
    b = max(0.5 - s, 0.0)
    return _SIGMA_M4 * 2.0 * (a * a * a - 4.0 * b * b * b)


@nb.njit(cache=True, inline="always")
def dw_unit(s: float, kid: int) -> float:
    """d w_unit / d s (branch-free, as w_unit)."""
    if kid == 0:
        t = max(1.0 - s, 0.0)
        t2 = t * t
        t5 = t2 * t2 * t
        # d/ds [(1-s)^6 (1 + 6s + 35/3 s^2)] = -56/3 s (1-s)^5 (1 + 5 s)
        return _SIGMA_WC4 * (-56.0 / 3.0) * s * t5 * (1.0 + 5.0 * s)
    a = max(1.0 - s, 0.0)
    b = max(0.5 - s, 0.0)
    return _SIGMA_M4 * 6.0 * (4.0 * b * b - a * a)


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


# -- gravitational softening ------------------------------------------------------------
@nb.njit(cache=True, inline="always")
def _f(s: float, kid: int) -> float:
    """Enclosed mass fraction f(s), 0 <= s < 1."""
    s2 = s * s
    s3 = s2 * s
    if kid == 0:  # Wendland C4
        s4 = s2 * s2
        return s3 * (165.0 / 8.0 + s2 * (-231.0 / 2.0 + s2 * (2475.0 / 4.0 + s * (
            -1155.0 + s * (1925.0 / 2.0 + s * (-396.0 + s * 525.0 / 8.0))))))
    if s < 0.5:  # cubic spline M4
        return s3 * (32.0 / 3.0 + s2 * (-192.0 / 5.0 + 32.0 * s))
    return (-1.0 / 15.0 + s3 * (64.0 / 3.0 + s * (-48.0 + s * (192.0 / 5.0
                                                                 - 32.0 / 3.0 * s))))


@nb.njit(cache=True, inline="always")
def _g(s: float, kid: int) -> float:
    """Potential shape g(s), 0 <= s < 1 (phi = -G m g / H)."""
    s2 = s * s
    if kid == 0:
        return (55.0 / 16.0 + s2 * (-165.0 / 16.0 + s2 * (231.0 / 8.0 + s2 * (
            -825.0 / 8.0 + s * (165.0 + s * (-1925.0 / 16.0 + s * (44.0 - s * 105.0
                                                                    / 16.0)))))))
    if s < 0.5:
        return 14.0 / 5.0 + s2 * (-16.0 / 3.0 + s2 * (48.0 / 5.0 - 32.0 / 5.0 * s))
    return (16.0 / 5.0 - 1.0 / (15.0 * s) + s2 * (-32.0 / 3.0 + s * (16.0 + s * (
        -48.0 / 5.0 + 32.0 / 15.0 * s))))


@nb.njit(cache=True, inline="always")
def force_factor(r: float, h: float, kid: int) -> float:
    """F(r, h) with a = -G m F r_vec: f(r / 2h) / r^3 inside the kernel, 1 / r^3 outside."""
    big_h = 2.0 * h
    if r >= big_h:
        return 1.0 / (r * r * r)
    s = r / big_h
    if s < 1e-6:
        # f(s) / r^3 -> f'''(0)/6 / H^3 (finite at the centre)
        lead = 165.0 / 8.0 if kid == 0 else 32.0 / 3.0
        return lead / (big_h * big_h * big_h)
    return _f(s, kid) / (r * r * r)


@nb.njit(cache=True, inline="always")
def potential_factor(r: float, h: float, kid: int) -> float:
    """P(r, h) with phi = -G m P: g(r / 2h) / 2h inside the kernel, 1 / r outside."""
    big_h = 2.0 * h
    if r >= big_h:
        return 1.0 / r
    return _g(r / big_h, kid) / big_h


@nb.njit(cache=True, inline="always")
def dphi_dh(r: float, h: float, kid: int) -> float:
    """d phi / dh of the kernel potential phi(r, h) = -P(r, h) (per unit G m):
    (2 / H^2) (g(s) - f(s) / s) inside the kernel (using g' = -f / s^2), 0 outside. Enters
    zeta_i of the energy-conserving softening terms (Price & Monaghan 2007 eqs. 26-27)."""
    big_h = 2.0 * h
    if r >= big_h:
        return 0.0
    s = r / big_h
    fs = _f(s, kid) / s if s > 0.0 else 0.0
    return 2.0 / (big_h * big_h) * (_g(s, kid) - fs)


@nb.njit(cache=True, inline="always")
def dphi_dh_unit(s: float, kid: int) -> float:
    """u(s) = g(s) - f(s) / s, so that dphi_dh(r, h) = (2 / H^2) u(r / H): branch-free
    polynomials for the density pass's grad-h sum over neighbours (Price & Monaghan 2007
    eqs. 26-27). The 1 / (15 s) terms of the cubic spline's outer g and f / s cancel, so no
    division is left; u(1) = 0 for both kernels (phi is Newtonian, independent of h, outside
    the kernel), and s is clipped there. Equal to dphi_dh to round-off
    (tests/unit/test_kernels.py)."""
    if kid == 0:  # Wendland C4: g - s^2 (f / s^3), the brackets of _g and _f combined
        t = min(s, 1.0)
        t2 = t * t
        return (55.0 / 16.0 + t2 * (-495.0 / 16.0 + t2 * (1155.0 / 8.0 + t2 * (
            -5775.0 / 8.0 + t * (1320.0 + t * (-17325.0 / 16.0 + t * (
                440.0 - t * 1155.0 / 16.0)))))))
    a = min(s, 0.5)   # the inner piece at min(s, 1/2), the outer at s clipped to [1/2, 1]
    a2 = a * a
    b = min(max(s, 0.5), 1.0)
    b2 = b * b
    u_in = 14.0 / 5.0 + a2 * (-16.0 + a2 * (48.0 - 192.0 / 5.0 * a))
    u_out = 16.0 / 5.0 + b2 * (-32.0 + b * (64.0 + b * (-48.0 + 64.0 / 5.0 * b)))
    return u_in if s < 0.5 else u_out


@nb.njit(cache=True, inline="always")
def pair_force_factor(r: float, h_i: float, h_j: float, kid: int) -> float:
    """The symmetric pair force factor (F(r, h_i) + F(r, h_j)) / 2, a_i = -G m_j F_ij r_ij
    (Price & Monaghan 2007 eq. 13)."""
    return 0.5 * (force_factor(r, h_i, kid) + force_factor(r, h_j, kid))


@nb.njit(cache=True, inline="always")
def pair_potential_factor(r: float, h_i: float, h_j: float, kid: int) -> float:
    """The symmetric pair potential factor (P(r, h_i) + P(r, h_j)) / 2, phi_i = -G m_j P_ij."""
    return 0.5 * (potential_factor(r, h_i, kid) + potential_factor(r, h_j, kid))


@nb.njit(cache=True, inline="always")
def softened_factors(r: float, inv_r: float, h: float, inv_h: float, kid: int):
    """(F, P) = (force_factor(r, h), potential_factor(r, h)) without branches or
    divisions, for vectorised pair loops (the caller passes 1 / r and 1 / h, shared between
    a pair's two sides and taken once per particle): f(s) / s^3 and g(s) as polynomials at
    s clipped to the support (and, for the cubic spline, each piece at s clipped to its own
    side of 1/2), the Newtonian 1/r^3 and 1/r chosen by selects outside 2h. Finite at r = 0
    (inv_r = inf: F is then the limit that force_factor's small-r branch gives), which
    needs error_model="numpy" in the caller. Equal to force_factor and potential_factor to
    round-off (tests/unit/test_kernels.py)."""
    inv_big_h = 0.5 * inv_h
    s = min(r * inv_big_h, 1.0)
    s2 = s * s
    if kid == 0:  # Wendland C4: f = s^3 (...), so f / s^3 is the bracket
        fs3 = 165.0 / 8.0 + s2 * (-231.0 / 2.0 + s2 * (2475.0 / 4.0 + s * (
            -1155.0 + s * (1925.0 / 2.0 + s * (-396.0 + s * 525.0 / 8.0)))))
        g = (55.0 / 16.0 + s2 * (-165.0 / 16.0 + s2 * (231.0 / 8.0 + s2 * (
            -825.0 / 8.0 + s * (165.0 + s * (-1925.0 / 16.0 + s * (44.0 - s * 105.0
                                                                    / 16.0)))))))
    else:  # cubic spline: the inner piece at a = min(s, 1/2), the outer at b = max(s, 1/2)
        a = min(s, 0.5)
        a2 = a * a
        b = max(s, 0.5)
        b2 = b * b
        inv_b = min(2.0 * h * inv_r, 2.0)  # 1 / max(s, 1/2), s = r / 2h
        fs3_in = 32.0 / 3.0 + a2 * (-192.0 / 5.0 + 32.0 * a)
        fs3_out = -inv_b * inv_b * inv_b / 15.0 + 64.0 / 3.0 + b * (-48.0 + b * (
            192.0 / 5.0 - 32.0 / 3.0 * b))
        g_in = 14.0 / 5.0 + a2 * (-16.0 / 3.0 + a2 * (48.0 / 5.0 - 32.0 / 5.0 * a))
        g_out = 16.0 / 5.0 - inv_b / 15.0 + b2 * (-32.0 / 3.0 + b * (16.0 + b * (
            -48.0 / 5.0 + 32.0 / 15.0 * b)))
        inner = s < 0.5
        fs3 = fs3_in if inner else fs3_out
        g = g_in if inner else g_out
    inside = r * inv_big_h < 1.0
    f_in = fs3 * inv_big_h * inv_big_h * inv_big_h
    f_out = inv_r * inv_r * inv_r
    p_in = g * inv_big_h
    return (f_in if inside else f_out), (p_in if inside else inv_r)

"""Gravitational softening consistent with the SPH kernels (Price & Monaghan 2007, sec. 2).

A particle is a mass m spread as m W(r, h) (support H = 2h). On the unit support s = r / H the
enclosed mass fraction and the potential are

    f(s) = 4 pi int_0^s w(t) t^2 dt,                   a(r) = -G m f(s) r_vec / r^3,
    g(s) = f(s) / s + 4 pi int_s^1 w(t) t dt,          phi(r) = -G m g(s) / H,

with f = 1 and g = 1/s (Newtonian) for s >= 1. The polynomials below are those integrals done
exactly for the two kernels of hybrid.sph.kernels (checked against quadrature in
tests/unit/test_gravity.py). A pair i, j uses the mean of the two particles' kernels,
phi_ij = (phi(r, h_i) + phi(r, h_j)) / 2, so forces are antisymmetric (Price & Monaghan 2007
eq. 13). Point masses are softened the same way with their softening length as h.
"""
from __future__ import annotations

import numba as nb

__all__ = ["force_factor", "potential_factor", "dphi_dh"]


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

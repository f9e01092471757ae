"""Equations of state: pressure and sound speed from (rho, u).

* ideal gas: P = (gamma - 1) rho u, c^2 = gamma P / rho;
* ideal gas + radiation (thesis eq. 1.9): u = 3/2 k T / (mu m_H) + a T^4 / rho, solved for T
  per particle (the quartic, by Newton from an upper bound so it converges monotonically),
  P = rho k T / (mu m_H) + a T^4 / 3, c^2 = Gamma_1 P / rho with
  Gamma_1 = (32 - 24 beta - 3 beta^2) / (24 - 21 beta), beta = P_gas / P (Chandrasekhar 1939;
  as StarSmasher's pressure.f).

Constants are passed in code units: ``k_over_mh`` = k_B / m_H (specific energy per K) and
``a_rad`` (energy density per K^4), from :class:`hybrid.units.UnitSystem`. Note eq. 1.9
assumes a monatomic ideal gas (gamma = 5/3) for the gas part.
"""
from __future__ import annotations

import math

import numba as nb
import numpy as np

__all__ = ["ideal_eos", "ideal_radiation_eos", "temperature_gas_radiation",
           "u_gas_radiation"]


@nb.njit(cache=True, parallel=True)
def ideal_eos(rho, u, gamma, pressure, cs):
    """P = (gamma - 1) rho u; c_s = sqrt(gamma P / rho). Writes pressure, cs (N,)."""
    for i in nb.prange(rho.shape[0]):
        p = (gamma - 1.0) * rho[i] * u[i]
        pressure[i] = p
        cs[i] = math.sqrt(gamma * p / rho[i]) if p > 0.0 else 0.0


@nb.njit(cache=True, inline="always")
def temperature_gas_radiation(rho, u, mu, k_over_mh, a_rad):
    """T from u = 3/2 (k/m_H) T / mu + a T^4 / rho (Newton from above; monotone)."""
    if u <= 0.0:
        return 0.0
    b = 1.5 * k_over_mh / mu
    c = a_rad / rho
    # both single-component solutions bound T from above; f is increasing and convex
    t = min(u / b, (u / c) ** 0.25)
    for _ in range(100):
        t3 = t * t * t
        f = c * t3 * t + b * t - u
        df = 4.0 * c * t3 + b
        dt = f / df
        t -= dt
        if abs(dt) <= 1e-15 * t:
            break
    return t


@nb.njit(cache=True, parallel=True)
def ideal_radiation_eos(rho, u, mu, k_over_mh, a_rad, pressure, cs, temperature):
    """Gas + radiation pressure and sound speed (thesis eq. 1.9). Writes (N,) outputs."""
    for i in nb.prange(rho.shape[0]):
        t = temperature_gas_radiation(rho[i], u[i], mu[i], k_over_mh, a_rad)
        temperature[i] = t
        pg = rho[i] * k_over_mh * t / mu[i]
        pr = a_rad * t * t * t * t / 3.0
        p = pg + pr
        pressure[i] = p
        if p > 0.0:
            beta = pg / p
            g1 = (32.0 - 24.0 * beta - 3.0 * beta * beta) / (24.0 - 21.0 * beta)
            cs[i] = math.sqrt(g1 * p / rho[i])
        else:
            cs[i] = 0.0


def u_gas_radiation(rho, temperature, mu, k_over_mh, a_rad):
    """Specific internal energy of eq. 1.9 (inverse of temperature_gas_radiation)."""
    t = np.asarray(temperature, dtype=np.float64)
    return 1.5 * k_over_mh * t / mu + a_rad * t**4 / rho


@nb.njit(cache=True)
def temperature_from_pressure(rho, p, mu, k_over_mh, a_rad):
    """T with P = rho (k/m_H) T / mu + a T^4 / 3 (Newton from above; P increases with T).
    Arrays (N,) -> (N,); for setting up stars from a profile's (rho, P)."""
    out = np.empty(rho.shape[0])
    for i in range(rho.shape[0]):
        b = rho[i] * k_over_mh / mu[i]
        c = a_rad / 3.0
        t = min(p[i] / b, (p[i] / c) ** 0.25)
        for _ in range(100):
            t3 = t * t * t
            dt = (c * t3 * t + b * t - p[i]) / (4.0 * c * t3 + b)
            t -= dt
            if abs(dt) <= 1e-15 * t:
                break
        out[i] = t
    return out


@nb.njit(cache=True, inline="always")
def entropy_gas_radiation(rho, t, mu, k_over_mh, a_rad):
    """Specific entropy of gas + radiation in units of k/m_H, up to a constant:
    s = (3/2 ln T - ln rho) / mu + 4 a T^3 / (3 rho k/m_H)."""
    return (1.5 * math.log(t) - math.log(rho)) / mu + 4.0 * a_rad * t * t * t / (
        3.0 * rho * k_over_mh)


@nb.njit(cache=True, parallel=True)
def u_on_adiabat(rho, s, mu, k_over_mh, a_rad, u):
    """u(rho, s) of gas + radiation: solve entropy_gas_radiation(rho, T) = s for T (Newton in
    ln T; ds/dlnT = 3/(2 mu) + 4 a T^3 / (rho k/m_H) > 0), then u of eq. 1.9. Writes u."""
    for i in nb.prange(rho.shape[0]):
        # the lower of the gas-only and radiation-only solutions, then Newton on ln T (s is
        # convex in ln T, so Newton from above is monotone). The gas-only guess overshoots
        # ln T by 4 (1 - beta) / (1.5 beta): fine for a star like the thesis's (beta ~ 0.9),
        # but at beta = 0.01 it is e^264 too hot and the entropy overflows
        lnt = (s[i] * mu[i] + math.log(rho[i])) / 1.5
        if s[i] > 0.0:
            lnt = min(lnt, math.log(3.0 * rho[i] * k_over_mh * s[i] / (4.0 * a_rad)) / 3.0)
        for _ in range(100):
            t = math.exp(lnt)
            f = entropy_gas_radiation(rho[i], t, mu[i], k_over_mh, a_rad) - s[i]
            df = 1.5 / mu[i] + 4.0 * a_rad * t * t * t / (rho[i] * k_over_mh)
            step = f / df
            if step > 2.0:
                step = 2.0
            lnt -= step
            if abs(step) < 1e-13:
                break
        t = math.exp(lnt)
        u[i] = 1.5 * k_over_mh * t / mu[i] + a_rad * t * t * t * t / rho[i]


@nb.njit(cache=True)
def entropy_gas_radiation_np(rho, t, mu, k_over_mh, a_rad):
    """entropy_gas_radiation over arrays (N,) -> (N,)."""
    out = np.empty(rho.shape[0])
    for i in range(rho.shape[0]):
        out[i] = entropy_gas_radiation(rho[i], t[i], mu[i], k_over_mh, a_rad)
    return out

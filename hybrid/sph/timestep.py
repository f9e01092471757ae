"""StarSmasher's SPH step limits (timestep.sph = "starsmasher").

StarSmasher (Gaburov, Lombardi & Portegies Zwart 2010; the code of the thesis's runs,
jalombar/starsmasher, Blackollider/src/tstep.f) gives each gas particle the step

    dt_i = 1 / (1/dt1 + 1/dt2 + 1/dt3 + 1/dt4),
    dt1 = cn1 h_i / sqrt(uijmax_i),            dt2 = cn2 sqrt(h_i / |a_i - abar_i|),
    dt3 = cn3 u_i / |du_i/dt|,                 dt4 = cn4 sqrt(uijmax_i) / |a_i - abar_i|,

a harmonic sum (where the default limits, hybrid.sph.hydro.Hydro.particle_timesteps, take
the smallest of three), and one global step, the smallest dt_i. The pieces as its source
computes them:

* uijmax_i (balAV3.f): the largest over i's neighbours j (r_ij < 2 h_i) of
  (f_i P_i / rho_i^2 + Pi_i / 2) rho_i, with the viscosity of nav = 3,
  Pi_i = f_i P_i / rho_i^2 (-2 alpha mu_i + 2 beta mu_i^2) on approaching pairs (0 else),
  mu_i = b_i v_ij . r_ij / (c_i r_ij), c_i^2 = 5/3 P_i / rho_i (its ``gam``) and its Balsara
  factor b_i = |div v| / (|div v| + |curl v| + 1e-5 c_i / h_i); f_i = 1 / Omega_i (grad-h).
  So uijmax_i = f_i P_i / rho_i max_j (1 - alpha mu_i + beta mu_i^2): a squared signal speed,
  (c_i^2 / gamma) in gas at rest, growing with the closing speed of the neighbours. Its
  alpha and beta are the scene's sph.av_alpha, sph.av_beta, whatever sph.viscosity.
* abar_i (advance.f90, vdotsm): the acceleration smoothed over i's own kernel,
  sum_j m_j W(r_ij, h_i) a_j / rho_i, the sum including i itself; a_j the whole
  acceleration (hydro, self-gravity, point masses). |a_i - abar_i| is the acceleration
  relative to the neighbourhood, so a star falling freely in the BH's field is not limited
  by the fall itself.
* du_i/dt: the whole heating rate, cooling and heating alike (|du/dt|).

cn2 or cn4 of inf (or StarSmasher's 1e30 "off", or more) drops its term; with both off the
smoothed acceleration is not computed. StarSmasher's own defaults (init.f) are cn1 = 0.5,
cn2 = cn3 = 0.06, cn4 = 1e30; the thesis's encounter runs (Blackollider/collision_files/
sph.input) use cn1 = 0.1, cn2 = 1e30, cn3 = 0.01, cn4 = 1e30.

Each prange iteration writes only its own particle's limit: the results do not depend on
the thread count.
"""
from __future__ import annotations

import math

import numba as nb
import numpy as np

from hybrid.kernels import kernel_w
from hybrid.tree.kdtree import build_tree
from hybrid.tree.neighbours import neighbour_lists, periodic_delta

__all__ = ["starsmasher_sph_timesteps", "OFF"]

# a Courant number at or above this switches its term off (StarSmasher's input files write
# 1.d30 for "off"; tstep.f's 1/dt term is then ~1e-30 of the others)
OFF = 1e30

# StarSmasher's gam: the viscosity's and the step's sound speed are those of gamma = 5/3
# whatever the equation of state (balAV3.f)
_GAM = 5.0 / 3.0
# balAV3.f's Balsara floor, 1e-5 c_i / h_i
_BAL_EPS = 1e-5


@nb.njit(cache=True, parallel=True)
def _limits(rows, count, pos, vel, acc, mass, h, rho, omega, pressure, u, du, divv, curlv,
            box, kid, alpha, beta, inv_cn1, inv_cn2, inv_cn3, inv_cn4, smooth, out):
    """out[i] = tstep.f's dt_i for every particle, over the neighbours rows[i, :count[i]]
    (j != i with r_ij < 2 h_i); inv_cn* = 1 / cn* (0: the term is off)."""
    for i in nb.prange(h.shape[0]):
        hi = h[i]
        ci = math.sqrt(_GAM * pressure[i] / rho[i])
        dv = abs(divv[i])
        bal = dv / (dv + curlv[i] + _BAL_EPS * ci / hi + 1e-300)
        # max_j (1 - alpha mu + beta mu^2); 0 with no neighbour (uijmax stays 0 in balAV3.f)
        fac = 0.0
        ax = ay = az = 0.0
        if smooth:
            w0 = mass[i] * kernel_w(0.0, hi, kid)
            ax, ay, az = w0 * acc[i, 0], w0 * acc[i, 1], w0 * acc[i, 2]
        for q in range(count[i]):
            j = rows[i, q]
            dx = periodic_delta(pos[i, 0] - pos[j, 0], box[0])
            dy = periodic_delta(pos[i, 1] - pos[j, 1], box[1])
            dz = periodic_delta(pos[i, 2] - pos[j, 2], box[2])
            r = math.sqrt(dx * dx + dy * dy + dz * dz)
            vdotr = ((vel[i, 0] - vel[j, 0]) * dx + (vel[i, 1] - vel[j, 1]) * dy
                     + (vel[i, 2] - vel[j, 2]) * dz)
            f = 1.0
            if vdotr < 0.0 and r > 0.0 and ci > 0.0:
                mu = bal * vdotr / (ci * r)
                f = 1.0 - alpha * mu + beta * mu * mu
            if f > fac:
                fac = f
            if smooth:
                w = mass[j] * kernel_w(r, hi, kid)
                ax += w * acc[j, 0]
                ay += w * acc[j, 1]
                az += w * acc[j, 2]
        uijmax = pressure[i] / (omega[i] * rho[i]) * fac
        inv = 0.0
        if uijmax > 0.0:
            inv += math.sqrt(uijmax) * inv_cn1 / hi
        if smooth:
            inv_rho = 1.0 / rho[i]
            dax = acc[i, 0] - ax * inv_rho
            day = acc[i, 1] - ay * inv_rho
            daz = acc[i, 2] - az * inv_rho
            da = math.sqrt(dax * dax + day * day + daz * daz)
            inv += inv_cn2 * math.sqrt(da / hi)
            if uijmax > 0.0:
                inv += inv_cn4 * da / math.sqrt(uijmax)
        if u[i] > 0.0:
            inv += inv_cn3 * abs(du[i]) / u[i]
        out[i] = 1.0 / inv if inv > 0.0 else np.inf


def _inverse(cn: float) -> float:
    return 0.0 if cn >= OFF else 1.0 / cn


def starsmasher_sph_timesteps(gas, acc, kid: int, alpha: float, beta: float, cn1: float,
                              cn2: float, cn3: float, cn4: float, box=None,
                              lists=None) -> np.ndarray:
    """Each gas particle's StarSmasher step dt_i (module docstring; tstep.f, balAV3.f's
    uijmax, advance.f90's vdotsm) at the state of the last density pass.

    ``acc`` (N, 3) is the whole acceleration (hydro, self-gravity, point masses); ``lists``
    = (rows, count), the density pass's gather lists (j != i with r_ij < 2 h_i), when they
    hold the current state; without them the neighbours are found on a new tree."""
    n = gas.n
    box = np.zeros(3) if box is None else np.asarray(box, np.float64)
    if lists is None:
        rows, count = _rows_from_tree(gas.pos, gas.h, box)
    else:
        rows, count = lists
    inv2, inv4 = _inverse(cn2), _inverse(cn4)
    out = np.empty(n)
    _limits(rows, count, gas.pos, gas.vel, np.ascontiguousarray(acc), gas.mass, gas.h,
            gas.rho, gas.omega, gas.pressure, gas.u, gas.du, gas.divv, gas.curlv, box,
            int(kid), float(alpha), float(beta), _inverse(cn1), inv2, _inverse(cn3), inv4,
            bool(inv2 > 0.0 or inv4 > 0.0), out)
    return out


def _rows_from_tree(pos, h, box):
    """(rows, count) of the neighbours j != i with r_ij < 2 h_i, found on a new tree."""
    n = pos.shape[0]
    offsets, flat = neighbour_lists(build_tree(pos), pos, 2.0 * h, box=box)
    count_self = np.diff(offsets)
    rows = np.zeros((n, max(int(count_self.max(initial=1)), 1)), np.int32)
    count = np.zeros(n, np.int32)
    own = np.repeat(np.arange(n), count_self)
    keep = flat != own
    flat, own = flat[keep], own[keep]
    count[:] = np.bincount(own, minlength=n)
    starts = np.concatenate(([0], np.cumsum(count)[:-1]))
    rows[own, np.arange(own.size) - starts[own]] = flat
    return rows, count

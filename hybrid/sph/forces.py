"""Momentum and energy equations in grad-h form, with artificial viscosity.

For particle i, summing over neighbours j with r_ij < 2 max(h_i, h_j)
(Springel & Hernquist 2002 eqs. 7 and 9; Price 2012 eqs. 35 and 38):

    dv_i/dt = - sum_j m_j [ P_i/(Omega_i rho_i^2) grad_i W_ij(h_i)
                           + P_j/(Omega_j rho_j^2) grad_i W_ij(h_j) + Pi_ij grad_i Wbar_ij ]
    du_i/dt =   P_i/(Omega_i rho_i^2) sum_j m_j v_ij . grad_i W_ij(h_i)
              + 1/2 sum_j m_j Pi_ij v_ij . grad_i Wbar_ij

with grad Wbar = (grad W(h_i) + grad W(h_j)) / 2. The pair terms are antisymmetric to the bit,
so linear momentum is conserved to round-off.

Viscosity Pi_ij (only for approaching pairs, v_ij . r_ij < 0):
* "standard" (Monaghan 1992 eq. 4.2; StarSmasher balAV3.f):
  mu_ij = hbar v_ij.r_ij / (r_ij^2 + 0.01 hbar^2), Pi = (-alpha cbar mu + beta mu^2) / rhobar;
* "signal" (Monaghan 1997; Price 2012 sec. 4.3): w = v_ij.r_ij / r_ij,
  v_sig = c_i + c_j - beta w, Pi = -alpha v_sig w / (2 rhobar);
both times the Balsara (1995) switch fbar = (f_i + f_j)/2,
f_i = |div v|_i / (|div v|_i + |curl v|_i + 1e-4 c_i / h_i).

Each prange iteration writes only index i: results do not depend on the thread count.
"""
from __future__ import annotations

import math

import numba as nb
import numpy as np

from hybrid.sph.kernels import kernel_dwdr
from hybrid.sph.neighbours import periodic_delta

__all__ = ["velocity_derivatives", "hydro_forces", "VISCOSITY_IDS"]

VISCOSITY_IDS = {"standard": 0, "signal": 1}


@nb.njit(cache=True, inline="always")
def _pair(i, j, pos, vel, box):
    """Minimum-image r_ij = r_i - r_j and v_ij = v_i - v_j, with r_ij^2."""
    dx = periodic_delta(pos[i, 0] - pos[j, 0], box[0])
    dy = periodic_delta(pos[i, 1] - pos[j, 1], box[1])
    dz = periodic_delta(pos[i, 2] - pos[j, 2], box[2])
    vx = vel[i, 0] - vel[j, 0]
    vy = vel[i, 1] - vel[j, 1]
    vz = vel[i, 2] - vel[j, 2]
    return dx, dy, dz, dx * dx + dy * dy + dz * dz, vx, vy, vz


@nb.njit(cache=True, parallel=True)
def velocity_derivatives(pos, vel, mass, h, rho, off, flat, box, kid, divv, curlv):
    """SPH div v and |curl v| at each particle (Monaghan 1992 eq. 4.3 form), (N,)."""
    n = pos.shape[0]
    for i in nb.prange(n):
        d = 0.0
        cx = cy = cz = 0.0
        hi = h[i]
        for k in range(off[i], off[i + 1]):
            j = flat[k]
            if j == i:
                continue
            dx, dy, dz, r2, vx, vy, vz = _pair(i, j, pos, vel, box)
            r = math.sqrt(r2)
            if r >= 2.0 * hi or r == 0.0:
                continue
            f = mass[j] * kernel_dwdr(r, hi, kid) / r
            d -= f * (vx * dx + vy * dy + vz * dz)
            cx += f * (vy * dz - vz * dy)
            cy += f * (vz * dx - vx * dz)
            cz += f * (vx * dy - vy * dx)
        divv[i] = d / rho[i]
        curlv[i] = math.sqrt(cx * cx + cy * cy + cz * cz) / rho[i]


@nb.njit(cache=True, parallel=True)
def hydro_forces(pos, vel, mass, h, rho, omega, pressure, cs, divv, curlv, off, flat, box,
                 kid, alpha, beta, balsara, visc, acc, du, vsig):
    """Hydrodynamic accelerations (written into acc (N, 3)), du/dt (du (N,)) and the largest
    pair signal speed of each particle (vsig (N,), for the Courant limit).

    off, flat: symmetric neighbour lists (r_ij < 2 max(h_i, h_j)).
    """
    n = pos.shape[0]
    for i in nb.prange(n):
        hi = h[i]
        pri = pressure[i] / (omega[i] * rho[i] * rho[i])
        fi = 1.0
        if balsara:
            dv = abs(divv[i])
            fi = dv / (dv + curlv[i] + 1e-4 * cs[i] / hi + 1e-300)
        ax = ay = az = 0.0
        dui = 0.0
        dvisc = 0.0
        vmax = cs[i]
        for k in range(off[i], off[i + 1]):
            j = flat[k]
            if j == i:
                continue
            dx, dy, dz, r2, vx, vy, vz = _pair(i, j, pos, vel, box)
            if r2 == 0.0:
                continue
            r = math.sqrt(r2)
            hj = h[j]
            gi = kernel_dwdr(r, hi, kid) / r  # grad_i W(h_i) = gi * r_ij
            gj = kernel_dwdr(r, hj, kid) / r
            prj = pressure[j] / (omega[j] * rho[j] * rho[j])
            vdotr = vx * dx + vy * dy + vz * dz
            pi_ij = 0.0
            if vdotr < 0.0:
                cbar = 0.5 * (cs[i] + cs[j])
                rhobar = 0.5 * (rho[i] + rho[j])
                fbar = 1.0
                if balsara:
                    dvj = abs(divv[j])
                    fj = dvj / (dvj + curlv[j] + 1e-4 * cs[j] / hj + 1e-300)
                    fbar = 0.5 * (fi + fj)
                if visc == 0:
                    hbar = 0.5 * (hi + hj)
                    mu = hbar * vdotr / (r2 + 0.01 * hbar * hbar)
                    pi_ij = fbar * (-alpha * cbar * mu + beta * mu * mu) / rhobar
                else:
                    w = vdotr / r
                    vs = cs[i] + cs[j] - beta * w
                    pi_ij = -fbar * 0.5 * alpha * vs * w / rhobar
                vs_pair = cs[i] + cs[j] - 3.0 * vdotr / r
            else:
                vs_pair = cs[i] + cs[j]
            if vs_pair > vmax:
                vmax = vs_pair
            gbar = 0.5 * (gi + gj)
            coef = mass[j] * (pri * gi + prj * gj + pi_ij * gbar)
            ax -= coef * dx
            ay -= coef * dy
            az -= coef * dz
            dui += mass[j] * gi * vdotr
            dvisc += mass[j] * pi_ij * gbar * vdotr
        acc[i, 0] = ax
        acc[i, 1] = ay
        acc[i, 2] = az
        du[i] = pri * dui + 0.5 * dvisc
        vsig[i] = vmax

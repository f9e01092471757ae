"""Density by kernel summation with h from a target neighbour number, grad-h terms.

rho_i = sum_j m_j W(r_ij, h_i) with h_i solving rho_i(h_i) = rho_h(h_i) =
m_i N_ngb / (4/3 pi (2 h_i)^3) (so that the kernel sphere of radius 2h holds N_ngb particle
masses; Springel & Hernquist 2002 eq. 5; Price 2012 eqs. 10-11), by Newton-Raphson with a
bisection safeguard per particle. The grad-h factor (Springel & Hernquist 2002 eq. 8)

    Omega_i = 1 + h_i / (3 rho_i) sum_j m_j dW(r_ij, h_i)/dh

enters the momentum and energy equations. "Limited h" (thesis sec. 3.2, eq. 3.1 behaviour):
h is clamped to [hfloor, hceiling], so h -> hfloor as rho -> infinity and h -> hceiling as
rho -> 0; a clamped h does not follow rho, so Omega_i = 1 there.
"""
from __future__ import annotations

import math

import numba as nb
import numpy as np

from hybrid.sph.kernels import kernel_w_dwdr_dwdh
from hybrid.sph.neighbours import neighbour_lists, periodic_delta
from hybrid.sph.tree import build_tree

__all__ = ["compute_density", "h_from_density"]

_TOL = 1e-10


@nb.njit(cache=True, inline="always")
def _sums(i, h, pos, mass, off, flat, box, kid):
    rho, drho = 0.0, 0.0
    x, y, z = pos[i, 0], pos[i, 1], pos[i, 2]
    for k in range(off[i], off[i + 1]):
        j = flat[k]
        dx = periodic_delta(pos[j, 0] - x, box[0])
        dy = periodic_delta(pos[j, 1] - y, box[1])
        dz = periodic_delta(pos[j, 2] - z, box[2])
        r = math.sqrt(dx * dx + dy * dy + dz * dz)
        if r < 2.0 * h:
            w, _, dwdh = kernel_w_dwdr_dwdh(r, h, kid)
            rho += mass[j] * w
            drho += mass[j] * dwdh
    return rho, drho


@nb.njit(cache=True, parallel=True)
def _iterate(pos, mass, h, off, flat, box, kid, n_ngb, hfloor, hceiling, search, rho, omega,
             ok):
    """Solve for h_i with the neighbours listed (all within search[i]); ok[i] False when the
    solution needs neighbours beyond the list."""
    n = pos.shape[0]
    c = n_ngb * 3.0 / (4.0 * math.pi * 8.0)
    for i in nb.prange(n):
        hmax = 0.5 * search[i]
        hi = min(h[i], hmax)
        lo_b, hi_b = 0.0, hmax
        conv = False
        r_s, d_s = 0.0, 0.0
        for _ in range(60):
            r_s, d_s = _sums(i, hi, pos, mass, off, flat, box, kid)
            rho_h = mass[i] * c / (hi * hi * hi)
            f = r_s - rho_h
            if f > 0.0:
                hi_b = hi
            else:
                lo_b = hi
            df = d_s + 3.0 * rho_h / hi
            if df > 0.0:
                step = f / df
                if abs(step) < _TOL * hi:
                    conv = True
                    break
                hn = hi - step
            else:
                hn = -1.0
            if not (lo_b < hn < hi_b):
                hn = 0.5 * (lo_b + hi_b)  # Newton left the bracket: bisect
                if hi_b - lo_b < _TOL * hi:
                    conv = True
                    hi = hn
                    break
            hi = hn
        clamped = False
        if hi < hfloor:
            hi, clamped = hfloor, True
        elif hi > hceiling:
            hi, clamped = hceiling, True
        if hi > hmax * (1.0 - 1e-6) and not (clamped and hi <= hmax):
            ok[i] = False  # needs a longer neighbour list
            h[i] = hi
            continue
        r_s, d_s = _sums(i, hi, pos, mass, off, flat, box, kid)
        h[i] = hi
        rho[i] = r_s
        omega[i] = 1.0 if clamped else 1.0 + hi / (3.0 * r_s) * d_s
        ok[i] = conv or clamped


def h_from_density(mass, rho, n_ngb):
    """h with (4/3) pi (2h)^3 rho = N_ngb m."""
    return 0.5 * (3.0 * n_ngb * mass / (4.0 * math.pi * rho)) ** (1.0 / 3.0)


def compute_density(pos, mass, h, *, kid, n_ngb, hfloor=0.0, hceiling=math.inf, box=None,
                    tree=None, max_rounds=12):
    """Update h in place and return (rho, omega, tree). pos (N, 3); mass, h (N,)."""
    box = np.zeros(3) if box is None else np.asarray(box, np.float64)
    tree = build_tree(pos) if tree is None else tree
    n = pos.shape[0]
    rho, omega = np.zeros(n), np.ones(n)
    ok = np.zeros(n, np.bool_)
    h_cap = hceiling if math.isfinite(hceiling) else np.inf
    search = np.minimum(2.0 * h * 1.25, 2.0 * h_cap * (1 + 1e-9))
    for _ in range(max_rounds):
        off, flat = neighbour_lists(tree, pos, search, box, False)
        _iterate(pos, mass, h, off, flat, box, kid, float(n_ngb), float(hfloor),
                 float(h_cap), search, rho, omega, ok)
        if ok.all():
            return rho, omega, tree
        # grow the list only where needed; converged particles keep their radius
        search = np.where(ok, search, search * 1.6)
    raise RuntimeError("density: smoothing lengths did not converge "
                       f"({int((~ok).sum())} particles)")

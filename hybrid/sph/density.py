"""Density by kernel summation with h from a target neighbour number, grad-h terms.

rho_i = sum_j m_j W(r_ij, h_i) with h_i solving rho_i(h_i) = rho_h(h_i) =
m_i N_ngb / (4/3 pi (2 h_i)^3) (so that the kernel sphere of radius 2h holds N_ngb particle
masses; Springel & Hernquist 2002 eq. 5; Price 2012 eqs. 10-11), by Newton-Raphson with a
bisection safeguard per particle. The grad-h factor (Springel & Hernquist 2002 eq. 8)

    Omega_i = 1 + h_i / (3 rho_i) sum_j m_j dW(r_ij, h_i)/dh

enters the momentum and energy equations. Two laws for h (sph.h_law):

* ``"neighbours"`` (default): the law above, h clamped to [hfloor, hceiling]; a clamped h
  does not follow rho, so Omega_i = 1 there.
* ``"limited"``: StarSmasher's limited h, thesis eq. 3.1 (Seitanakis 2019 sec. 3.1;
  advance.f90's bonetfuncd, its "sph.passivelyAdvected" a, b, d),

      h_i = d + 1 / (1/a + b_i rho_i^(1/3)),   d = hfloor, a = hceiling - hfloor,

  smooth between h -> hfloor as rho -> infinity and h -> hceiling as rho -> 0. StarSmasher
  fixes b_i = (1/(h_i - d) - 1/a) / rho_i^(1/3) when it first gives particle i the h of
  nnopt neighbours (initialize_parent.f), h_i = d + 1/(1/h_n + 1/a): that is b_i = 1 / (h_n
  rho^(1/3)) = (32 pi / (3 N_ngb m_i))^(1/3), a constant of the particle's mass and the
  neighbour number alone, so it is computed here, not carried. Equivalently
  rho_law(h) = m_i c (1/(h - d) - 1/a)^3 with c = 3 N_ngb / (32 pi) (the neighbour law is
  d = 0, a = infinity), and dh/drho = -(1/3) b_i rho^(-2/3) (h - d)^2 in Omega_i and zeta_i
  (advance.f90: f(i) = 1/Omega_i, zeta(i)).
"""
from __future__ import annotations

import math

import numba as nb
import numpy as np

from hybrid.kernels import dphi_dh, dphi_dh_unit, dw_unit, w_unit
from hybrid.tree.kdtree import build_tree
from hybrid.tree.neighbours import (CHUNK_LEAVES, gather, is_periodic, leaf_nodes,
                                    periodic_delta, stage_candidates, stage_capacity,
                                    staged_dist2)

__all__ = ["compute_density", "h_from_density", "point_mass_zeta", "h_log_slope", "H_LAWS",
           "DensityError"]


class DensityError(RuntimeError):
    """The smoothing lengths of ``n_pending`` particles found no solution of the density-h
    relation (sph.h_law) within the search's rounds."""

    def __init__(self, n_pending: int):
        self.n_pending = n_pending
        super().__init__(f"density: smoothing lengths did not converge ({n_pending} "
                         "particles)")

#: sph.h_law: the neighbour law clamped to [hfloor, hceiling], or thesis eq. 3.1
H_LAWS = ("neighbours", "limited")

# Newton stops when its step is below _TOL h (h then meets rho h^3 = const to ~_TOL; the
# sums are those at the returned h). 1e-6 (Phantom uses 1e-4) saves the confirming
# iterations: density pass 583 -> 442 ms on Sedov 97k (C4, 128 neighbours), and the energy
# errors of tests/validation/test_energy_convergence.py agree with those at 1e-10 to 7
# digits.
_TOL = 1e-6
# First-round search radius / current kernel radius: h moves by well under 5% per step
# (the Courant limit), and the few particles whose h outgrows it are redone alone. 1.05
# instead of 1.1 gathers 13% fewer candidates: density pass 115 -> 104 ms (thesis scene,
# N = 2e4, C4 with 128 neighbours), 448 -> 417 ms (Sedov 97k, C4 128), unchanged with the
# cubic spline at 58 neighbours (benchmarks/coupled_step.py, sph_throughput.py, at 4ec3ae2,
# interleaved medians).
_MARGIN = 1.05
# the pass's lists when it keeps none (never written then)
_NO_ROWS, _NO_COUNT = np.zeros((1, 1), np.int32), np.zeros(1, np.int32)


@nb.njit(cache=True, inline="always")
def _law(h, mi, c, limited, d, inv_a):
    """(rho_law(h), d rho_law / dh) of the h-rho law (module docstring)."""
    if not limited:
        r = mi * c / (h * h * h)
        return r, -3.0 * r / h
    x = h - d
    g = 1.0 / x - inv_a
    r = mi * c * g * g * g
    return r, -3.0 * mi * c * g * g / (x * x)


@nb.njit(cache=True, inline="always")
def _slope(h, rho, mi, c, limited, d):
    """s = -(rho / h) dh/drho of the law at (h, rho): 1/3 for the neighbour law,
    (1/3) b rho^(1/3) (h - d)^2 / h with b = (m c)^(-1/3) for eq. 3.1."""
    if not limited:
        return 1.0 / 3.0
    x = h - d
    return (rho / (mi * c)) ** (1.0 / 3.0) * x * x / (3.0 * h)


# Not inline="always" (numba IR inlining): called once per particle, its loop over the
# neighbours dominates the call; inlined into the parallel _density_pass it made numba compile
# that pass in 50 s instead of 36 s (a cold process, one thread, 2026-12-17), the pass running
# within 2% as fast either way (benchmarks/sph_throughput.py --res 36, medians 299 / 304 ms)
@nb.njit(cache=True)
def _solve_h(h0, mi, rb, mb, m, c, hmax, kid, tol, limited, d, inv_a):
    """Newton-Raphson for rho(h) = rho_law(h) (m_i c / h^3, or eq. 3.1 with ``limited``,
    h in (d, d + a)) with a bisection bracket.

    Returns (h, converged, rho, drho/dh); rho and drho/dh are the sums at the returned h when
    Newton converged (the last step was below tolerance, so h is the point they were summed
    at), and -1 after a bisection exit (the caller then sums again)."""
    lo_b, hi_b = 0.0, hmax
    if limited:
        lo_b = d
        if inv_a > 0.0:
            hi_b = min(hmax, d + 1.0 / inv_a)
    hi = min(h0, hi_b)
    if hi <= lo_b:
        hi = 0.5 * (lo_b + hi_b)
    # Newton converges quadratically: after a step of s h the residual is ~ (f''/2f') s^2 h
    # ~ s^2 h (the kernels' rho(h) bends on the scale h), so a step below 0.3 sqrt(tol) h
    # lands within ~0.1 tol h of the root and is taken without summing again to confirm it
    # (the caller sums rho and Omega at the new h in its div v loop)
    one_step = 0.3 * math.sqrt(tol)
    for _ in range(60):
        # rho = H^-3 sum m w(s), d rho/dh = -(3 rho + H^-3 sum m s w'(s)) / h, s = r / H,
        # H = 2h (the kernels' dW/dh identity); one multiply per entry, no divisions
        inv_big_h = 0.5 / hi
        sw, ssdw = _h_sums(m, rb, mb, inv_big_h, kid)
        inv_h3 = inv_big_h * inv_big_h * inv_big_h
        r_s = sw * inv_h3
        d_s = -(3.0 * r_s + ssdw * inv_h3) / hi
        rho_h, drho_h = _law(hi, mi, c, limited, d, inv_a)
        f = r_s - rho_h
        if f > 0.0:
            hi_b = hi
        else:
            lo_b = hi
        df = d_s - drho_h
        if df > 0.0:
            step = f / df
            if abs(step) < tol * hi:
                return hi, True, r_s, d_s
            hn = hi - step
            if abs(step) < one_step * hi and lo_b < hn < hi_b:
                return hn, True, -1.0, 0.0
        else:
            hn = -1.0
        if not (lo_b < hn < hi_b):
            hn = 0.5 * (lo_b + hi_b)  # Newton left the bracket: bisect
            if hi_b - lo_b < tol * hi:
                return hn, True, -1.0, 0.0
        hi = hn
    return hi, False, -1.0, 0.0


# The neighbour sums (h's Newton iteration, div v, curl v, zeta) over contiguous arrays,
# with reassociation (and fused multiply-adds) allowed so that LLVM vectorises the
# reductions, and numpy's error model (no ZeroDivisionError check: an early exit that
# blocks vectorisation; the callers pass r > 0 only). Not the other fast-math flags:
# "no NaNs" would let max(1 - s, 0) in the kernels turn a NaN into 0 and hide a broken
# state from the driver's finite check. Round-off differs from a sequential sum, the same
# at any thread count (each particle's sums are its own).
_SUM_MATH = {"reassoc", "contract"}


@nb.njit(cache=True, fastmath=_SUM_MATH, error_model="numpy")
def _velocity_sums(n, rb, mb, ex, ux, inv_big_h, kid):
    """(sum_j m_j w'(s)/r (v_ij . r_ij), the curl's three sums) over the n neighbours
    (times 1/H^4 by the caller: dW/dr = w'(s) / H^4, s = r / H; Monaghan 1992 eq. 4.3);
    the sign: div v = -sum m_j (v_ij . grad W_ij) / rho."""
    dv = 0.0
    cx = cy = cz = 0.0
    for q in range(n):
        r = rb[q]
        f = mb[q] * dw_unit(r * inv_big_h, kid) / r
        dx, dy, dz = ex[0, q], ex[1, q], ex[2, q]
        vx, vy, vz = ux[0, q], ux[1, q], ux[2, q]
        dv -= f * (vx * dx + vy * dy + vz * dz)
        cx += f * (vy * dz - vz * dy)
        cy += f * (vz * dx - vx * dz)
        cz += f * (vx * dy - vy * dx)
    return dv, cx, cy, cz


@nb.njit(cache=True, fastmath=_SUM_MATH, error_model="numpy")
def _h_sums(m, rb, mb, inv_big_h, kid):
    """(sum_j m_j w(s_j), sum_j m_j s_j w'(s_j)), s_j = r_j / H, over the m candidates (w is
    0 beyond the support: no branch): rho(h) and its h-derivative in _solve_h."""
    sw, ssdw = 0.0, 0.0
    for q in range(m):
        sq = rb[q] * inv_big_h
        sw += mb[q] * w_unit(sq, kid)
        ssdw += mb[q] * sq * dw_unit(sq, kid)
    return sw, ssdw


@nb.njit(cache=True, fastmath=_SUM_MATH, error_model="numpy")
def _zeta_sum(n, rb, mb, inv_big_h, kid):
    """sum_j m_j dphi(r_ij, h)/dh over the n neighbours, without the factor 2 / H^2
    (hybrid.kernels.dphi_dh_unit)."""
    zs = 0.0
    for q in range(n):
        zs += mb[q] * dphi_dh_unit(rb[q] * inv_big_h, kid)
    return zs


@nb.njit(cache=True)
def _pending_leaves(leaves, perm, start, end, pending):
    """The leaves (of ``leaves``, in their order) that hold a pending particle."""
    out = np.empty(leaves.shape[0], leaves.dtype)
    n = 0
    for leaf in leaves:
        for k in range(start[leaf], end[leaf]):
            if pending[perm[k]]:
                out[n] = leaf
                n += 1
                break
    return out[:n]


@nb.njit(cache=True, parallel=True)
def _density_pass(pos, vel, mass, h, search, pending, leaves, perm, start, end, left, right,
                  lo, hi, box, kid, n_ngb, hfloor, hceiling, limited, rho, omega, divv,
                  curlv, want_zeta, zeta, tol, want_lists, rows, count, chunk, ordered, spos,
                  smass, svel):
    """One round over the leaves holding pending particles: solve h_i with the neighbours
    within search[i]; pending[i] stays True when the solution needs a longer reach. The
    neighbours are read from spos, smass, svel: copies of pos, mass, vel in tree order
    when ``ordered`` (row k the particle perm[k]), else those arrays themselves. With
    want_lists, a particle that finishes writes its neighbours j != i with r_ij < 2 h_i (in
    the gather's order) to rows[i, :count[i]] (count[i] is the true number even when the
    row is too short to hold them; the caller checks)."""
    nl = leaves.shape[0]
    n_chunks = (nl + chunk - 1) // chunk
    c = n_ngb * 3.0 / (4.0 * math.pi * 8.0)
    inv_a = 1.0 / (hceiling - hfloor) if limited and hceiling < np.inf else 0.0
    dummy = np.zeros(1)
    periodic = is_periodic(box)
    for ch in nb.prange(n_chunks):
        cand = np.empty(256, np.int64)
        stack = np.empty(128, np.int64)
        rb = np.empty(512)
        mb = np.empty(512)
        jb = np.empty(512, np.int64)
        bpos = np.empty((3, 512))
        bsh = np.empty((3, 512))
        bidx = np.empty(512, np.int64)
        d2 = np.empty(512)
        ex = np.empty((3, 512))
        ux = np.empty((3, 512))
        for li in range(ch * chunk, min(nl, (ch + 1) * chunk)):
            leaf = leaves[li]
            reach = 0.0
            for k in range(start[leaf], end[leaf]):
                if pending[perm[k]]:
                    reach = max(reach, search[perm[k]])
            if reach == 0.0:
                continue
            cand, nc = gather(leaf, reach, False, dummy, left, right, lo, hi, box, cand, stack)
            # room for every candidate of the leaf, so that no particle's loop below has to
            # grow (reassign) the buffers: with the reassignment inside those loops (almost
            # never taken) the distance tests ran ~2x slower (measured,
            # docs/log/2026-12-14-performance.md)
            n_cand = stage_capacity(cand, nc, start, end)
            if n_cand > rb.shape[0]:
                size = max(n_cand, 2 * rb.shape[0])
                rb, mb, jb = np.empty(size), np.empty(size), np.empty(size, np.int64)
                bpos, bsh = np.empty((3, size)), np.empty((3, size))
                bidx, d2 = np.empty(size, np.int64), np.empty(size)
                ex, ux = np.empty((3, size)), np.empty((3, size))
            n_st, wrap = stage_candidates(leaf, reach, cand, nc, spos, perm, ordered, start,
                                          end, lo, hi, box, bpos, bsh, bidx)
            for k in range(start[leaf], end[leaf]):
                i = perm[k]
                if not pending[i]:
                    continue
                x, y, z = pos[i, 0], pos[i, 1], pos[i, 2]
                s2 = search[i] * search[i]
                staged_dist2(x, y, z, bpos, bsh, n_st, wrap, box, d2)
                m = 0
                for p in range(n_st):
                    # written always, kept when inside: no unpredictable branch (about a
                    # third of the staged candidates are inside)
                    rb[m] = d2[p]
                    jb[m] = p
                    m += d2[p] < s2
                for q in range(m):
                    rb[q] = math.sqrt(rb[q])
                    mb[q] = smass[bidx[jb[q]]]
                hmax = 0.5 * search[i]
                hs, conv, r_s, d_s = _solve_h(h[i], mass[i], rb, mb, m, c, hmax, kid, tol,
                                              limited, hfloor, inv_a)
                clamped = False
                if limited:
                    pass  # eq. 3.1 keeps h in (hfloor, hceiling) by itself
                elif hs < hfloor:
                    hs, clamped = hfloor, True
                elif hs > hceiling:
                    hs, clamped = hceiling, True
                h[i] = hs
                if hs > hmax * (1.0 - 1e-6) and not (clamped and hs <= hmax):
                    continue  # needs a longer reach: stays pending
                if not (conv or clamped):
                    continue
                pending[i] = False
                # rho and Omega (Springel & Hernquist 2002 eq. 8) at the final h (the Newton
                # sums when it converged there), div v and curl v (Monaghan 1992 eq. 4.3 form)
                # from the same gather neighbours, r < 2 h_i
                resum = clamped or r_s < 0.0
                if resum:
                    r_s, d_s = 0.0, 0.0
                # the neighbours inside 2h (r > 0), compacted without branches: which of
                # the staged candidates are inside is a coin toss per pair, and a
                # mispredicted branch in the loop below cost more than the copy
                two_h = 2.0 * hs
                n_in = 0
                m_self = 0.0  # the mass at r = 0: i itself (and any particle on top of it)
                vix, viy, viz = vel[i, 0], vel[i, 1], vel[i, 2]
                for q in range(m):
                    r = rb[q]
                    m_self += mb[q] * (r == 0.0)
                    rb[n_in] = r
                    mb[n_in] = mb[q]
                    jb[n_in] = jb[q]
                    n_in += (r < two_h) & (r > 0.0)
                # their separations and relative velocities copied contiguously, for the
                # vectorised sums below
                for q in range(n_in):
                    p = jb[q]
                    b = bidx[p]
                    ex[0, q] = x - bpos[0, p]
                    ex[1, q] = y - bpos[1, p]
                    ex[2, q] = z - bpos[2, p]
                    ux[0, q] = vix - svel[b, 0]
                    ux[1, q] = viy - svel[b, 1]
                    ux[2, q] = viz - svel[b, 2]
                if periodic:  # bsh is not written in an open box
                    for q in range(n_in):
                        p = jb[q]
                        ex[0, q] += bsh[0, p]
                        ex[1, q] += bsh[1, p]
                        ex[2, q] += bsh[2, p]
                if wrap:
                    for q in range(n_in):
                        ex[0, q] = periodic_delta(ex[0, q], box[0])
                        ex[1, q] = periodic_delta(ex[1, q], box[1])
                        ex[2, q] = periodic_delta(ex[2, q], box[2])
                if want_lists:
                    for q in range(min(n_in, rows.shape[1])):
                        b = bidx[jb[q]]
                        rows[i, q] = perm[b] if ordered else b
                    count[i] = n_in
                # W = w(s) / H^3, dW/dr = w'(s) / H^4, dW/dh = -(3 W + r dW/dr) / h with
                # s = r / H, H = 2h (hybrid.kernels): one division per particle, not three
                # per neighbour
                inv_big_h = 0.5 / hs
                inv_h3 = inv_big_h * inv_big_h * inv_big_h
                inv_h4 = inv_h3 * inv_big_h
                inv_hs = 2.0 * inv_big_h
                if resum:
                    w = w_unit(0.0, kid) * inv_h3
                    r_s, d_s = m_self * w, -3.0 * m_self * w * inv_hs
                    for q in range(n_in):
                        r = rb[q]
                        sq = r * inv_big_h
                        w = w_unit(sq, kid) * inv_h3
                        r_s += mb[q] * w
                        dwdr = dw_unit(sq, kid) * inv_h4
                        d_s -= mb[q] * (3.0 * w + r * dwdr) * inv_hs
                dv, cx, cy, cz = _velocity_sums(n_in, rb, mb, ex, ux, inv_big_h, kid)
                dv *= inv_h4
                cx *= inv_h4
                cy *= inv_h4
                cz *= inv_h4
                zs = _zeta_sum(n_in, rb, mb, inv_big_h, kid) if want_zeta else 0.0
                # dphi/dh = (2 / H^2) u(s) (hybrid.kernels.dphi_dh_unit), the factor once here
                zs *= 2.0 * inv_big_h * inv_big_h
                rho[i] = r_s
                divv[i] = dv / r_s
                # Omega_i = 1 - (dh/drho) drho/dh and zeta_i = (dh/drho) sum_j m_j
                # dphi(r_ij, h_i)/dh, dh/drho = -h / (3 rho) (the neighbour law; 0 for a
                # clamped h, which does not follow rho) or -s h / rho (eq. 3.1)
                if limited:
                    sl = _slope(hs, r_s, mass[i], c, True, hfloor) * hs / r_s
                    omega[i] = 1.0 + sl * d_s
                    if want_zeta:
                        zeta[i] = -sl * zs
                else:
                    omega[i] = 1.0 if clamped else 1.0 + hs / (3.0 * r_s) * d_s
                    if want_zeta:
                        zeta[i] = 0.0 if clamped else -hs / (3.0 * r_s) * zs
                curlv[i] = math.sqrt(cx * cx + cy * cy + cz * cz) / r_s



@nb.njit(cache=True, parallel=True)
def _point_mass_zeta(pos, h, rho, mass, c, hfloor, hceiling, limited, pm_pos, pm_mass, kid,
                     idx, zeta):
    for t in nb.prange(idx.shape[0]):
        i = idx[t]
        hi = h[i]
        if not limited and (hi <= hfloor or hi >= hceiling):
            continue   # a clamped h does not follow rho: no grad-h term
        zs = 0.0
        for k in range(pm_pos.shape[0]):
            dx = pos[i, 0] - pm_pos[k, 0]
            dy = pos[i, 1] - pm_pos[k, 1]
            dz = pos[i, 2] - pm_pos[k, 2]
            zs += pm_mass[k] * dphi_dh(math.sqrt(dx * dx + dy * dy + dz * dz), hi, kid)
        # the pair potential is 1/2 [phi(eps_k) + phi(h_i)]: the same 1/2 as a gas pair's,
        # which the force pass applies (zeta_i / (2 Omega_i))
        if limited:
            zeta[i] += -_slope(hi, rho[i], mass[i], c, True, hfloor) * hi / rho[i] * zs
        else:
            zeta[i] += -hi / (3.0 * rho[i]) * zs


def point_mass_zeta(pos, h, rho, hfloor, hceiling, pm_pos, pm_mass, kid, zeta, idx=None,
                    law="neighbours", mass=None, n_ngb=0.0):
    """Add the point masses' grad-h term to zeta_i = (dh/drho) sum_j m_j dphi(r_ij, h_i)/dh
    (in place; ``idx``: only these particles, default all), for the gas <-> point-mass
    gravity averaged over both softenings (hybrid.gravity.point_mass, StarSmasher's form):
    dh/drho = -h / (3 rho) (eq. 3.1, ``law = "limited"`` with the particles' ``mass`` and
    ``n_ngb``: -(1/3) b rho^(-2/3) (h - d)^2), and each point mass within 2 h_i counts as one
    more neighbour of mass M_k, as StarSmasher's bonetsumwithzeta (advance.f90) sums it."""
    idx = (np.arange(pos.shape[0], dtype=np.int64) if idx is None
           else np.ascontiguousarray(idx, np.int64))
    limited = _is_limited(law)
    c = n_ngb * 3.0 / (4.0 * math.pi * 8.0)
    _point_mass_zeta(pos, h, rho, rho if mass is None else mass, c, float(hfloor),
                     float(hceiling), limited,
                     np.ascontiguousarray(pm_pos, np.float64),
                     np.ascontiguousarray(pm_mass, np.float64), int(kid), idx, zeta)

def _is_limited(law: str) -> bool:
    if law not in H_LAWS:
        raise ValueError(f"h law {law!r}: must be one of {H_LAWS}")
    return law == "limited"


def h_from_density(mass, rho, n_ngb, hfloor=0.0, hceiling=math.inf, law="neighbours"):
    """h of the law at density rho: (4/3) pi (2h)^3 rho = N_ngb m (clamped to [hfloor,
    hceiling] when they are given), or eq. 3.1 with ``law = "limited"``
    (module docstring)."""
    h_n = 0.5 * (3.0 * n_ngb * mass / (4.0 * math.pi * rho)) ** (1.0 / 3.0)
    if not _is_limited(law):
        return np.clip(h_n, hfloor, hceiling) if (hfloor > 0.0 or hceiling < math.inf) \
            else h_n
    inv_a = 1.0 / (hceiling - hfloor) if math.isfinite(hceiling) else 0.0
    return hfloor + 1.0 / (inv_a + 1.0 / h_n)


def h_log_slope(h, rho, mass, n_ngb, hfloor, law):
    """s_i = -d ln h / d ln rho of the law at each particle (arrays): 1/3 for the
    neighbour law, (1/3) b rho^(1/3) (h - d)^2 / h for eq. 3.1 (module docstring). h
    drifts as d ln h = s div v dt / Omega between density sums."""
    if not _is_limited(law):
        return 1.0 / 3.0
    c = n_ngb * 3.0 / (4.0 * math.pi * 8.0)
    return np.cbrt(rho / (mass * c)) * (h - hfloor) ** 2 / (3.0 * h)


def compute_density(pos, mass, h, *, kid, n_ngb, hfloor=0.0, hceiling=math.inf, box=None,
                    tree=None, vel=None, zeta=None, max_rounds=12, active=None, out=None,
                    tol=_TOL, lists=None, law="neighbours"):
    """Update h in place and return (rho, omega, divv, curlv, tree).

    ``law``: "neighbours" (N_ngb within 2h, clamped to [hfloor, hceiling]) or "limited"
    (thesis eq. 3.1 between hfloor and hceiling; module docstring).

    pos (N, 3); mass, h (N,); vel (N, 3) or None (then div v = curl v = 0); zeta (N,) or
    None: when given, filled with the softening grad-h terms of self-gravity. The first round
    searches 1.05 x the current kernel radius (h changes by well under 5% per step); particles
    whose h grows beyond their reach are redone alone with a 1.6x longer one.

    ``active`` (bool (N,)) limits the pass to those particles (their neighbours are all
    particles, at their current positions); ``out`` = (rho, omega, divv, curlv) arrays to
    update in place at the active particles (the others keep their values). ``tree`` may be
    a refitted one (hybrid.tree.refit_tree). ``tol``: Newton stops when its step is
    below tol h (default 1e-6, see _TOL; finite-difference checks of h(rho) need less).

    ``lists`` = (rows (N, K) int32, count (N,) int32): filled with each particle's gather
    neighbours, j != i with r_ij < 2 h_i at the final h, for the force pass to reuse
    (hybrid.sph.forces.hydro_forces); count[i] > K means row i was too short (the entries
    past K are missing). Only for a pass over all particles (not with ``active``).
    """
    limited = _is_limited(law)
    box = np.zeros(3) if box is None else np.asarray(box, np.float64)
    tree = build_tree(pos) if tree is None else tree
    vel = np.zeros_like(pos) if vel is None else vel
    n = pos.shape[0]
    if out is None:
        rho, omega = np.zeros(n), np.ones(n)
        divv, curlv = np.zeros(n), np.zeros(n)
    else:
        rho, omega, divv, curlv = out
    pending = np.ones(n, np.bool_) if active is None else np.array(active, np.bool_)
    h_cap = hceiling if math.isfinite(hceiling) else np.inf
    # (in place: the Bridge's substeps call this for a few particles, where numpy's
    # temporaries were a third of the call)
    search = 2.0 * h
    search *= _MARGIN
    if math.isfinite(h_cap):
        np.minimum(search, 2.0 * h_cap * (1 + 1e-9), out=search)
    leaves = leaf_nodes(tree)
    if lists is not None and active is not None:
        raise ValueError("compute_density: neighbour lists need a pass over all particles")
    rows, count = lists if lists is not None else (_NO_ROWS, _NO_COUNT)
    chunk = CHUNK_LEAVES
    # a pass over all particles reads the neighbours from tree-ordered copies (each node's
    # particles contiguous; the copies cost one gather of N rows); a pass over a few (the
    # Bridge's substeps) from the arrays themselves, where N rows would cost more than
    # the pass
    ordered = active is None
    if ordered:
        spos, smass, svel = pos[tree.perm], mass[tree.perm], vel[tree.perm]
    else:
        spos, smass, svel = pos, mass, vel
    for round_ in range(max_rounds):
        if active is not None or round_ > 0:
            # only the leaves with work: a pass over a few particles (the Bridge's
            # substeps, a round redoing the few that outgrew their reach) then costs
            # nothing per idle leaf (each chunk of leaves allocates its buffers), in
            # chunks small enough to share among the threads (each particle writes only
            # its own entries: the chunks do not change the result)
            leaves = _pending_leaves(leaves, tree.perm, tree.start, tree.end, pending)
            chunk = max(1, min(CHUNK_LEAVES, -(-leaves.shape[0] // (4 * nb.get_num_threads()))))
        _density_pass(pos, vel, mass, h, search, pending, leaves, tree.perm, tree.start,
                      tree.end, tree.left, tree.right, tree.lo, tree.hi, box, kid,
                      float(n_ngb), float(hfloor), float(h_cap), limited, rho, omega, divv,
                      curlv,
                      zeta is not None, zeta if zeta is not None else rho, float(tol),
                      lists is not None, rows, count, chunk, ordered, spos, smass, svel)
        if not pending.any():
            return rho, omega, divv, curlv, tree
        # grow the reach only where needed; finished particles are not revisited
        search = np.where(pending, search * 1.6, search)
    raise DensityError(int(pending.sum()))

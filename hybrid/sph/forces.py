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
f_i = |div v|_i / (|div v|_i + |curl v|_i + 1e-4 c_i / h_i);
* "starsmasher" (StarSmasher's balAV3.f, nav = 3, the code of the thesis's runs): each
  particle its own mu_i = f_i v_ij.r_ij / (c_i r_ij) and
  Pi_i = P_i / (Omega_i rho_i^2) (-2 alpha mu_i + 2 beta mu_i^2) with its own kernel
  gradient; the pair's viscous acceleration is -m_j (Pi_i grad W(h_i) + Pi_j grad W(h_j))/2
  and particle i is heated by m_j Pi_i v_ij . grad W(h_i) / 2, its own half; f_i has
  1e-5 c_i / h_i, and c_i^2 = 5/3 P_i / rho_i (StarSmasher's ``gam``, also in the step's
  signal speed; hybrid.sph.hydro passes that c).

The pass that walks the tree writes only index i in each prange iteration; the passes over
the pair lists and over a subset sum each pair once, both sides, into fixed work items
(hybrid.parallel): results do not depend on the thread count.
"""
from __future__ import annotations

import math

import numba as nb
import numpy as np

from hybrid.kernels import dw_unit
from hybrid.parallel import (PASS_ITEMS, SUBSET_ITEMS, add_item_sums, item_range,
                             max_items)
from hybrid.tree.kdtree import node_hmax
from hybrid.tree.neighbours import (CHUNK_LEAVES, gather, leaf_nodes, periodic_delta,
                                    point_node_dist2)

__all__ = ["hydro_forces", "hydro_subset_forces", "list_work_arrays", "VISCOSITY_IDS"]

VISCOSITY_IDS = {"standard": 0, "signal": 1, "starsmasher": 2}
_NONE = np.empty(0, np.int64)


@nb.njit(cache=True, parallel=True)
def _particle_terms(h, rho, omega, pressure, cs, divv, curlv, zeta, use_zeta, balsara, pr,
                    fbal, zt, inv_h, bal_eps):
    """Per-particle factors of the pair terms, computed once instead of once per pair:
    P / (Omega rho^2), the Balsara factor, zeta / (2 Omega) and 1 / (2h)."""
    for i in nb.prange(h.shape[0]):
        pr[i] = pressure[i] / (omega[i] * rho[i] * rho[i])
        if balsara:
            dv = abs(divv[i])
            fbal[i] = dv / (dv + curlv[i] + bal_eps * cs[i] / h[i] + 1e-300)
        else:
            fbal[i] = 1.0
        zt[i] = 0.5 * zeta[i] / omega[i] if use_zeta else 0.0
        inv_h[i] = 0.5 / h[i]


@nb.njit(cache=True, parallel=True)
def _forces(pos, vel, mass, h, rho, pr, fbal, zt, inv_h, cs, use_zeta, leaves,
            rmax_node, perm, start, end, left, right, lo, hi, box, kid, alpha, beta, balsara,
            visc, acc, du, vsig):
    nl = leaves.shape[0]
    n_chunks = (nl + CHUNK_LEAVES - 1) // CHUNK_LEAVES
    no_set = np.zeros(1, np.int8)
    for ch in nb.prange(n_chunks):
        cand = np.empty(256, np.int64)
        stack = np.empty(128, np.int64)
        for li in range(ch * CHUNK_LEAVES, min(nl, (ch + 1) * CHUNK_LEAVES)):
            leaf = leaves[li]
            reach = 0.0
            for k in range(start[leaf], end[leaf]):
                reach = max(reach, 2.0 * h[perm[k]])
            cand, nc = gather(leaf, reach, True, rmax_node, left, right, lo, hi, box, cand,
                              stack)
            for k in range(start[leaf], end[leaf]):
                _particle_forces(perm[k], cand, nc, rmax_node, perm, start, end, lo, hi, pos,
                                 vel, mass, h, rho, pr, fbal, zt, inv_h, cs, use_zeta, box,
                                 kid, alpha, beta, balsara, visc, acc, du, vsig, no_set)


@nb.njit(cache=True, inline="always")
def _pair(i, j, dx, dy, dz, r2, h_i, inv_hi, inv_hi4, vel, h, rho, pr, fbal, zt, inv_h, cs,
          use_zeta, kid, alpha, beta, balsara, visc):
    """The terms of pair (i, j), r_ij^2 = r2 > 0 inside 2 max(h_i, h_j): the bracket of the
    momentum equation (b_p: pressure and viscosity; b_z: softening grad-h), the kernel
    gradients g_i, g_j (grad_i W(h) = g r_ij), Pi_ij, gbar, the viscous gradient term of
    j's du (vis_j), v_ij . r_ij and the pair signal speed. b_p and b_z are symmetric in i and
    j: the force on j is the same bracket times m_i, with r_ji = -r_ij. Standard and signal
    viscosity: Pi_ij gbar is symmetric and vis_j = Pi_ij gbar; StarSmasher's: Pi_ij gbar is
    i's own Pi_i g_i and vis_j = Pi_j g_j (each side heated by its own)."""
    vx = vel[i, 0] - vel[j, 0]
    vy = vel[i, 1] - vel[j, 1]
    vz = vel[i, 2] - vel[j, 2]
    r = math.sqrt(r2)
    inv_r = 1.0 / r
    # grad_i W(h) = dW/dr / r * r_ij with dW/dr = w'(r / H) / H^4, H = 2h
    gi = dw_unit(r * inv_hi, kid) * inv_hi4 * inv_r
    inv_hj = inv_h[j]
    gj = dw_unit(r * inv_hj, kid) * (inv_hj * inv_hj) * (inv_hj * inv_hj) * inv_r
    vdotr = vx * dx + vy * dy + vz * dz
    # only approaching pairs are viscous: with v.r clipped at 0 the same formulas give
    # Pi_ij = 0 and the bare signal speed for receding ones, without a branch that a
    # neighbour loop mispredicts half the time
    vd_in = min(vdotr, 0.0)
    w = vd_in * inv_r
    pi_ij = 0.0
    if visc != 2:
        cbar = 0.5 * (cs[i] + cs[j])
        rhobar = 0.5 * (rho[i] + rho[j])
        fbar = 1.0
        if balsara:
            fbar = 0.5 * (fbal[i] + fbal[j])
        if visc == 0:
            hbar = 0.5 * (h_i + h[j])
            mu = hbar * vd_in / (r2 + 0.01 * hbar * hbar)
            pi_ij = fbar * (-alpha * cbar * mu + beta * mu * mu) / rhobar
        else:
            vs = cs[i] + cs[j] - beta * w
            pi_ij = -fbar * 0.5 * alpha * vs * w / rhobar
    vs_pair = cs[i] + cs[j] - 3.0 * w
    gbar = 0.5 * (gi + gj)
    if visc == 2:
        # StarSmasher (balAV3.f, nav = 3): each side its own Pi_i = P_i/(Omega_i rho_i^2)
        # (-2 alpha mu_i + 2 beta mu_i^2), mu_i = f_i v_ij.r_ij / (c_i r_ij), with its own
        # kernel gradient; the pair's viscous force is the mean of the two, and each side
        # is heated by its own half
        pi_ij = gbar = vis_j = 0.0
        if vdotr < 0.0 and cs[i] > 0.0 and cs[j] > 0.0:
            mu_i = fbal[i] * vdotr * inv_r / cs[i]
            mu_j = fbal[j] * vdotr * inv_r / cs[j]
            pi_ij = pr[i] * mu_i * (-2.0 * alpha + 2.0 * beta * mu_i) * gi
            gbar = 1.0
            vis_j = pr[j] * mu_j * (-2.0 * alpha + 2.0 * beta * mu_j) * gj
        b_p = pr[i] * gi + pr[j] * gj + 0.5 * (pi_ij + vis_j)
    else:
        vis_j = pi_ij * gbar
        b_p = pr[i] * gi + pr[j] * gj + pi_ij * gbar
    # softening grad-h terms (Price & Monaghan 2007 eq. 25), G = 1
    b_z = zt[i] * gi + zt[j] * gj if use_zeta else 0.0
    return b_p, b_z, gi, gj, pi_ij, gbar, vis_j, vdotr, vs_pair


@nb.njit(cache=True, inline="always")
def _add_other_side(acc, du, vsig, j, cj, dx, dy, dz, du_j, vs_pair):
    """Particle j's side of a pair summed once: acceleration cj r_ij (r_ji = -r_ij), du/dt
    and the pair signal speed."""
    acc[j, 0] += cj * dx
    acc[j, 1] += cj * dy
    acc[j, 2] += cj * dz
    du[j] += du_j
    vsig[j] = max(vsig[j], vs_pair)


@nb.njit(cache=True, inline="always")
def _particle_forces(i, cand, nc, rmax_node, perm, start, end, lo, hi, pos, vel, mass, h, rho,
                     pr, fbal, zt, inv_h, cs, use_zeta, box, kid, alpha, beta, balsara, visc,
                     acc, du, vsig, in_set):
    """Sum the pair terms of particle i over the particles of the candidate nodes with
    r_ij < 2 max(h_i, h_j) into acc[i], du[i], vsig[i]. With an in_set code array (longer
    than 1: 0 outside the set, 1 a member, 2 excluded), i is in the set and each pair is
    summed once: j outside the set, or in it with j > i, also receives its side of the pair
    (m_i times the bracket, and its du term) added to acc[j], du[j]; pairs with a member
    j < i are left to j, and pairs with an excluded j are not summed (they belong to a
    faster level of the Bridge's split, hybrid.bridge). These are the pair
    forces of a subset of particles, equal and opposite to the bit (callers give each work
    item its own acc, du, vsig)."""
    scatter = in_set.shape[0] > 1
    h_i = h[i]
    inv_hi = inv_h[i]
    inv_hi4 = (inv_hi * inv_hi) * (inv_hi * inv_hi)
    xi, yi, zi = pos[i, 0], pos[i, 1], pos[i, 2]
    pri = pr[i]
    ax = ay = az = 0.0
    dui = 0.0
    dvisc = 0.0
    vmax = cs[i]
    two_hi2 = 4.0 * h_i * h_i
    for q in range(nc):
        node = cand[q]
        rn = max(2.0 * h_i, rmax_node[node])
        d2 = point_node_dist2(xi, yi, zi, lo, hi, node, box)
        if d2 >= rn * rn:
            continue
        # the leaf's particles come by decreasing h (perm is the h-sorted one): when the node
        # is beyond i's own kernel (r_ij >= d > 2 h_i), only j with 2 h_j > d can pair, and
        # the first j without ends the leaf (most leaves that reach a particle in a dense
        # clump do so through one or two large-h particles)
        beyond = d2 >= two_hi2
        for kk in range(start[node], end[node]):
            j = perm[kk]
            if beyond and 4.0 * h[j] * h[j] <= d2:
                break
            if scatter and in_set[j] != 0 and (j < i or in_set[j] == 2):
                # a pair of two members: summed (both sides) by the lower index; with an
                # excluded particle: another level's
                continue
            dx = periodic_delta(xi - pos[j, 0], box[0])
            dy = periodic_delta(yi - pos[j, 1], box[1])
            dz = periodic_delta(zi - pos[j, 2], box[2])
            r2 = dx * dx + dy * dy + dz * dz
            reach = 2.0 * max(h_i, h[j])
            if r2 >= reach * reach or r2 == 0.0:
                continue  # (r2 == 0 is i itself) rejected before any velocity load
            b_p, b_z, gi, gj, pi_ij, gbar, vis_j, vdotr, vs_pair = _pair(
                i, j, dx, dy, dz, r2, h_i, inv_hi, inv_hi4, vel, h, rho, pr, fbal, zt, inv_h,
                cs, use_zeta, kid, alpha, beta, balsara, visc)
            vmax = max(vmax, vs_pair)
            coef = mass[j] * b_p
            if use_zeta:
                coef += mass[j] * b_z
            ax -= coef * dx
            ay -= coef * dy
            az -= coef * dz
            dui += mass[j] * gi * vdotr
            dvisc += mass[j] * pi_ij * gbar * vdotr
            if scatter:  # j > i if a member (above)
                _add_other_side(acc, du, vsig, j, mass[i] * (b_p + b_z), dx, dy, dz,
                                mass[i] * (pr[j] * gj + 0.5 * vis_j) * vdotr, vs_pair)
    if scatter:
        acc[i, 0] += ax
        acc[i, 1] += ay
        acc[i, 2] += az
        du[i] += pri * dui + 0.5 * dvisc
        vsig[i] = max(vsig[i], vmax)
    else:
        acc[i, 0] = ax
        acc[i, 1] = ay
        acc[i, 2] = az
        du[i] = pri * dui + 0.5 * dvisc
        vsig[i] = vmax


@nb.njit(cache=True, parallel=True)
def _forces_lists(rows, count, pos, vel, mass, h, rho, pr, fbal, zt, inv_h, cs, use_zeta,
                  box, kid, alpha, beta, balsara, visc, acc_p, du_p, vsig_p):
    """Every pair once, from the gather lists of the density pass (rows[i, :count[i]]: all
    j != i with r_ij < 2 h_i). The pair (i, j) is in i's row, or j's, or both; it is summed
    by the row that holds it, and by the lower index when both do (the test is the density
    pass's own, sqrt(r_ij^2) < 2 h_j, on the same r_ij^2, so the two rows agree to the bit on
    which pairs they share). Each pair adds both sides: m_j times the bracket to i, m_i times
    it to j, equal and opposite. Work item t takes the particles item_range(t, N, T) and sums
    into acc_p[t], du_p[t], vsig_p[t] (zeroed here; hybrid.parallel)."""
    n = h.shape[0]
    n_items = acc_p.shape[0]
    for t in nb.prange(n_items):
        acc, du, vsig = acc_p[t], du_p[t], vsig_p[t]
        acc[:, :] = 0.0
        du[:] = 0.0
        vsig[:] = 0.0
        lo_i, hi_i = item_range(t, n, n_items)
        for i in range(lo_i, hi_i):
            h_i = h[i]
            inv_hi = inv_h[i]
            inv_hi4 = (inv_hi * inv_hi) * (inv_hi * inv_hi)
            xi, yi, zi = pos[i, 0], pos[i, 1], pos[i, 2]
            ax = ay = az = 0.0
            dui = 0.0
            dvisc = 0.0
            vmax = cs[i]
            for q in range(count[i]):
                j = rows[i, q]
                dx = periodic_delta(xi - pos[j, 0], box[0])
                dy = periodic_delta(yi - pos[j, 1], box[1])
                dz = periodic_delta(zi - pos[j, 2], box[2])
                r2 = dx * dx + dy * dy + dz * dz
                if j < i and math.sqrt(r2) < 2.0 * h[j]:
                    continue  # also in j's row: j sums it
                b_p, b_z, gi, gj, pi_ij, gbar, vis_j, vdotr, vs_pair = _pair(
                    i, j, dx, dy, dz, r2, h_i, inv_hi, inv_hi4, vel, h, rho, pr, fbal, zt,
                    inv_h, cs, use_zeta, kid, alpha, beta, balsara, visc)
                vmax = max(vmax, vs_pair)
                b = b_p + b_z if use_zeta else b_p
                ci = mass[j] * b
                ax -= ci * dx
                ay -= ci * dy
                az -= ci * dz
                dui += mass[j] * gi * vdotr
                dvisc += mass[j] * pi_ij * gbar * vdotr
                _add_other_side(acc, du, vsig, j, mass[i] * b, dx, dy, dz,
                                mass[i] * (pr[j] * gj + 0.5 * vis_j) * vdotr, vs_pair)
            acc[i, 0] += ax
            acc[i, 1] += ay
            acc[i, 2] += az
            du[i] += pr[i] * dui + 0.5 * dvisc
            if vmax > vsig[i]:
                vsig[i] = vmax


@nb.njit(cache=True, parallel=True)
def _subset_forces(m_leaves, m_start, m_sorted, in_set, pos, vel, mass, h, rho, pr, fbal, zt,
                   inv_h, cs, use_zeta, rmax_node, perm, start, end, left, right, lo, hi, box,
                   kid, alpha, beta, balsara, visc, acc_p, du_p, vsig_p):
    """Every pair with at least one particle in the set, both sides. The members are grouped
    by leaf (m_sorted[m_start[l]:m_start[l + 1]] in leaf m_leaves[l]; one walk per leaf);
    work item t sums its leaves into acc_p[t], du_p[t], vsig_p[t] (each pair writes to two
    particles, so items cannot share arrays)."""
    nml = m_leaves.shape[0]
    n_items = acc_p.shape[0]
    for t in nb.prange(n_items):
        cand = np.empty(256, np.int64)
        stack = np.empty(128, np.int64)
        acc, du, vsig = acc_p[t], du_p[t], vsig_p[t]
        acc[:] = 0.0
        du[:] = 0.0
        vsig[:] = 0.0
        lo_l, hi_l = item_range(t, nml, n_items)
        for li in range(lo_l, hi_l):
            reach = 0.0
            for q in range(m_start[li], m_start[li + 1]):
                reach = max(reach, 2.0 * h[m_sorted[q]])
            cand, nc = gather(m_leaves[li], reach, True, rmax_node, left, right, lo, hi, box,
                              cand, stack)
            for q in range(m_start[li], m_start[li + 1]):
                _particle_forces(m_sorted[q], cand, nc, rmax_node, perm, start, end, lo, hi,
                                 pos, vel, mass, h, rho, pr, fbal, zt, inv_h, cs, use_zeta,
                                 box, kid, alpha, beta, balsara, visc, acc, du, vsig, in_set)


@nb.njit(cache=True, parallel=True)
def _h_sorted_perm(perm, start, end, leaves, h):
    """perm with each leaf's particles in order of decreasing h (insertion sort: a leaf holds
    at most LEAF particles); ties keep the tree's order."""
    out = perm.copy()
    for li in nb.prange(leaves.shape[0]):
        leaf = leaves[li]
        for k in range(start[leaf] + 1, end[leaf]):
            p = out[k]
            hp = h[p]
            m = k - 1
            while m >= start[leaf] and h[out[m]] < hp:
                out[m + 1] = out[m]
                m -= 1
            out[m + 1] = p
    return out


@nb.njit(cache=True)
def _by_leaf(members, exclude, perm, start, end, leaves, n):
    """The members grouped by leaf, leaves in tree order, each leaf's members in tree
    order: (leaf of each group, group starts (+ the end), members in that order), and the
    set marks (1 member, 2 excluded, 0 neither). One pass over the leaves with the marks
    (a member's leaf is found through the tree's order, not sorted for)."""
    in_set = np.zeros(n, np.int8)
    for q in range(members.shape[0]):
        in_set[members[q]] = 1
    for q in range(exclude.shape[0]):
        in_set[exclude[q]] = 2
    m_leaves = np.empty(members.shape[0], np.int64)
    m_start = np.empty(members.shape[0] + 1, np.int64)
    m_sorted = np.empty(members.shape[0], np.int64)
    g = 0
    c = 0
    for leaf in leaves:
        first = c
        for k in range(start[leaf], end[leaf]):
            i = perm[k]
            if in_set[i] == 1:
                m_sorted[c] = i
                c += 1
        if c > first:
            m_leaves[g] = leaf
            m_start[g] = first
            g += 1
    m_start[g] = c
    return m_leaves[:g], m_start[:g + 1], m_sorted[:c], in_set


@nb.njit(cache=True, parallel=True)
def _reduce_items(acc_p, du_p, vsig_p, acc, du, vsig):
    """acc, du = the items' partial sums added in item order; vsig = their maximum (one
    pass for the three)."""
    n_items = acc_p.shape[0]
    for i in nb.prange(du.shape[0]):
        ax, ay, az = acc_p[0, i, 0], acc_p[0, i, 1], acc_p[0, i, 2]
        d, v = du_p[0, i], vsig_p[0, i]
        for t in range(1, n_items):
            ax += acc_p[t, i, 0]
            ay += acc_p[t, i, 1]
            az += acc_p[t, i, 2]
            d += du_p[t, i]
            v = max(v, vsig_p[t, i])
        acc[i, 0] = ax
        acc[i, 1] = ay
        acc[i, 2] = az
        du[i] = d
        vsig[i] = v


def hydro_forces(tree, pos, vel, mass, h, rho, omega, pressure, cs, divv, curlv, box, kid,
                 alpha, beta, balsara, visc, acc, du, vsig, zeta=None, lists=None,
                 work=None):
    """Hydrodynamic accelerations (written into acc (N, 3)), du/dt (du (N,)) and the largest
    pair signal speed of each particle (vsig (N,), for the Courant limit), summed over all j
    with r_ij < 2 max(h_i, h_j). With zeta (self-gravity on), the softening grad-h force
    terms are added to acc.

    The pairs come from ``lists`` = (rows, count) when given (the density pass's gather
    lists at these positions and h, hybrid.sph.density.compute_density; every row complete):
    each pair is then summed once, both sides (_forces_lists); ``work`` = (acc_p, du_p,
    vsig_p) of shapes (T, N, 3), (T, N), (T, N) may be passed to reuse the work items'
    partial-sum arrays. Otherwise they are found on ``tree`` (built on these positions) and
    each particle sums its own side of its pairs."""
    use_zeta = zeta is not None
    n = h.shape[0]
    pr, fbal, zt, inv_h = np.empty(n), np.empty(n), np.empty(n), np.empty(n)
    _particle_terms(h, rho, omega, pressure, cs, divv, curlv, zeta if use_zeta else rho,
                    use_zeta, bool(balsara), pr, fbal, zt, inv_h,
                    1e-5 if visc == 2 else 1e-4)
    if lists is not None:
        rows, count = lists
        if count.shape[0] != n or (n and int(count.max()) > rows.shape[1]):
            raise ValueError("hydro_forces: neighbour lists incomplete (rows too short)")
        acc_p, du_p, vsig_p = work if work is not None else list_work_arrays(n)
        _forces_lists(rows, count, pos, vel, mass, h, rho, pr, fbal, zt, inv_h, cs, use_zeta,
                      np.asarray(box, np.float64), kid, float(alpha), float(beta),
                      bool(balsara), int(visc), acc_p, du_p, vsig_p)
        _reduce(acc_p, du_p, vsig_p, acc, du, vsig)
        return
    rmax = node_hmax(tree.perm, tree.start, tree.end, tree.left, tree.right, 2.0 * h)
    perm = _h_sorted_perm(tree.perm, tree.start, tree.end, tree.leaves, h)
    _forces(pos, vel, mass, h, rho, pr, fbal, zt, inv_h, cs, use_zeta, leaf_nodes(tree), rmax,
            perm, tree.start, tree.end, tree.left, tree.right, tree.lo, tree.hi,
            np.asarray(box, np.float64), kid, float(alpha), float(beta), bool(balsara),
            int(visc), acc, du, vsig)


def _reduce(acc_p, du_p, vsig_p, acc, du, vsig):
    """acc, du = the items' partial sums added in item order; vsig = their maximum."""
    add_item_sums(acc_p, acc)
    add_item_sums(du_p, du)
    max_items(vsig_p, vsig)


def list_work_arrays(n):
    """The partial-sum arrays of the list-driven force pass for n particles (reusable)."""
    t = PASS_ITEMS
    return np.empty((t, n, 3)), np.empty((t, n)), np.empty((t, n))


def hydro_subset_forces(tree, members, pos, vel, mass, h, rho, omega, pressure, cs, divv,
                        curlv, box, kid, alpha, beta, balsara, visc, acc, du, vsig, zeta=None,
                        exclude=None):
    """The pair forces of every pair with at least one particle in ``members`` (int array)
    and none in ``exclude`` (int array or None), both sides, written into acc, du (zeroed
    first) and vsig (the largest pair signal speed, over these pairs, for the members and
    the particles they touch; 0 elsewhere). With ``exclude`` the particles of the faster
    levels of the Bridge's split: the pairs whose fastest particle is in ``members``.

    The same pair terms as hydro_forces, so hydro_forces minus this is the force of the pairs
    with no member (the members' own totals agree with hydro_forces to round-off: a pair of
    two members is summed once, by the lower index, so in another order), and both parts
    conserve momentum to round-off: the Bridge gives the members' pairs the coupling
    substeps (hybrid.driver)."""
    n = h.shape[0]
    members = np.ascontiguousarray(members, np.int64)
    # members grouped by leaf, leaves and each leaf's members in tree order (one numba
    # pass: the argsort and np.unique it replaced were ~15% of a late substep of the
    # thesis's method at N = 1000, 2026-12-22)
    m_leaves, m_start, m_sorted, in_set = _by_leaf(
        members, _NONE if exclude is None else np.ascontiguousarray(exclude, np.int64),
        tree.perm, tree.start, tree.end, tree.leaves, n)
    rmax = node_hmax(tree.perm, tree.start, tree.end, tree.left, tree.right, 2.0 * h)
    use_zeta = zeta is not None
    pr, fbal, zt, inv_h = np.empty(n), np.empty(n), np.empty(n), np.empty(n)
    _particle_terms(h, rho, omega, pressure, cs, divv, curlv, zeta if use_zeta else rho,
                    use_zeta, bool(balsara), pr, fbal, zt, inv_h,
                    1e-5 if visc == 2 else 1e-4)
    n_items = max(1, min(SUBSET_ITEMS, m_leaves.shape[0]))
    # (zeroed by their items)
    acc_p, du_p, vsig_p = np.empty((n_items, n, 3)), np.empty((n_items, n)), np.empty((n_items, n))
    _subset_forces(m_leaves, m_start, m_sorted, in_set, pos, vel, mass, h,
                   rho, pr, fbal, zt, inv_h, cs, use_zeta, rmax,
                   _h_sorted_perm(tree.perm, tree.start, tree.end, tree.leaves, h), tree.start,
                   tree.end, tree.left, tree.right, tree.lo, tree.hi,
                   np.asarray(box, np.float64), kid, float(alpha), float(beta),
                   bool(balsara), int(visc), acc_p, du_p, vsig_p)
    _reduce_items(acc_p, du_p, vsig_p, acc, du, vsig)

"""Direct-summation softened gravity: the reference for the tree, and the method for small N.

a_i = -G sum_{j != i} m_j F_ij r_ij,  phi_i = -G sum_{j != i} m_j P_ij with the pair factors
F_ij = (F(r, h_i) + F(r, h_j)) / 2 and P_ij likewise (hybrid.kernels.pair_force_factor,
pair_potential_factor). O(N^2); each prange iteration writes only its own i.
"""
from __future__ import annotations

import math

import numba as nb
import numpy as np

from hybrid.kernels import pair_force_factor, pair_potential_factor
from hybrid.tree.kdtree import node_hmax
from hybrid.tree.neighbours import gather_box, point_node_dist2

__all__ = ["direct_gravity", "removal_change"]


@nb.njit(cache=True, parallel=True)
def _direct(pos, mass, h, kid, acc, pot):
    n = pos.shape[0]
    for i in nb.prange(n):
        ax = ay = az = 0.0
        p = 0.0
        for j in range(n):
            if j == i:
                continue
            dx = pos[i, 0] - pos[j, 0]
            dy = pos[i, 1] - pos[j, 1]
            dz = pos[i, 2] - pos[j, 2]
            r = math.sqrt(dx * dx + dy * dy + dz * dz)
            f = mass[j] * pair_force_factor(r, h[i], h[j], kid)
            ax -= f * dx
            ay -= f * dy
            az -= f * dz
            p -= mass[j] * pair_potential_factor(r, h[i], h[j], kid)
        acc[i, 0] = ax
        acc[i, 1] = ay
        acc[i, 2] = az
        pot[i] = p


def direct_gravity(pos, mass, h, kid: int, G: float = 1.0):
    """Softened accelerations (N, 3) and potentials (N,) by direct summation."""
    n = pos.shape[0]
    acc, pot = np.zeros((n, 3)), np.zeros(n)
    _direct(np.ascontiguousarray(pos, np.float64), np.ascontiguousarray(mass, np.float64),
            np.ascontiguousarray(h, np.float64), int(kid), acc, pot)
    return G * acc, G * pot


@nb.njit(cache=True, parallel=True)
def _removal_change(pos, mass, h_old, h_new, changed, is_changed, kid, acc, pot):
    n = pos.shape[0]
    for i in nb.prange(n):
        xi, yi, zi = pos[i, 0], pos[i, 1], pos[i, 2]
        ax = ay = az = 0.0
        p = 0.0
        # the pairs whose softening changed: with a changed particle (every pair of one);
        # the gone particles' pull is _gone_pull's, added before
        m = n if is_changed[i] else changed.shape[0]
        for q in range(m):
            k = q if is_changed[i] else changed[q]
            if k == i:
                continue
            dx = xi - pos[k, 0]
            dy = yi - pos[k, 1]
            dz = zi - pos[k, 2]
            r2 = dx * dx + dy * dy + dz * dz
            reach = 2.0 * max(max(h_old[i], h_new[i]), max(h_old[k], h_new[k]))
            if r2 >= reach * reach:
                continue   # Newtonian at both softenings: no change
            r = math.sqrt(r2)
            df = mass[k] * (pair_force_factor(r, h_new[i], h_new[k], kid)
                            - pair_force_factor(r, h_old[i], h_old[k], kid))
            ax -= df * dx
            ay -= df * dy
            az -= df * dz
            p -= mass[k] * (pair_potential_factor(r, h_new[i], h_new[k], kid)
                            - pair_potential_factor(r, h_old[i], h_old[k], kid))
        acc[i, 0] += ax
        acc[i, 1] += ay
        acc[i, 2] += az
        pot[i] += p


@nb.njit(cache=True, parallel=True)
def _gone_pull(pos, h_old, gpos, gmass, gh, kid, acc, pot):
    """The removed particles' pair pull on every particle (its own i per iteration)."""
    for i in nb.prange(pos.shape[0]):
        xi, yi, zi = pos[i, 0], pos[i, 1], pos[i, 2]
        ax = ay = az = 0.0
        p = 0.0
        for g in range(gpos.shape[0]):
            dx = xi - gpos[g, 0]
            dy = yi - gpos[g, 1]
            dz = zi - gpos[g, 2]
            r = math.sqrt(dx * dx + dy * dy + dz * dz)
            f = gmass[g] * pair_force_factor(r, h_old[i], gh[g], kid)
            ax += f * dx
            ay += f * dy
            az += f * dz
            p += gmass[g] * pair_potential_factor(r, h_old[i], gh[g], kid)
        acc[i, 0] += ax
        acc[i, 1] += ay
        acc[i, 2] += az
        pot[i] += p


@nb.njit(cache=True)
def _changed_pairs(pos, mass, h_old, h_new, changed, is_changed, radius, rmax_node, perm,
                   start, end, left, right, lo, hi, kid, acc, pot):
    """The change of every pair with a changed particle, found on a tree: the pairs within
    2 max(h_old, h_new) of either side (a symmetric search; beyond, both softenings give
    Newton's 1/r). Serial: a pair writes both its sides, and there are only
    ~n_changed N_ngb of them."""
    box = np.zeros(3)
    zero = (0.0, 0.0, 0.0)
    cand = np.empty(256, np.int64)
    stack = np.empty(128, np.int64)
    for q in range(changed.shape[0]):
        c = changed[q]
        xc, yc, zc = pos[c, 0], pos[c, 1], pos[c, 2]
        rc = radius[c]
        cand, nc = gather_box((xc, yc, zc), zero, rc, True, rmax_node, left, right, lo, hi,
                              box, cand, stack)
        for t in range(nc):
            node = cand[t]
            rn = max(rc, rmax_node[node])
            if point_node_dist2(xc, yc, zc, lo, hi, node, box) >= rn * rn:
                continue
            for kk in range(start[node], end[node]):
                k = perm[kk]
                if k == c or (is_changed[k] and k < c):
                    continue   # each pair of two changed particles once
                dx = xc - pos[k, 0]
                dy = yc - pos[k, 1]
                dz = zc - pos[k, 2]
                r2 = dx * dx + dy * dy + dz * dz
                reach = max(rc, radius[k])
                if r2 >= reach * reach:
                    continue
                r = math.sqrt(r2)
                df = (pair_force_factor(r, h_new[c], h_new[k], kid)
                      - pair_force_factor(r, h_old[c], h_old[k], kid))
                dp = (pair_potential_factor(r, h_new[c], h_new[k], kid)
                      - pair_potential_factor(r, h_old[c], h_old[k], kid))
                acc[c, 0] -= mass[k] * df * dx
                acc[c, 1] -= mass[k] * df * dy
                acc[c, 2] -= mass[k] * df * dz
                acc[k, 0] += mass[c] * df * dx
                acc[k, 1] += mass[c] * df * dy
                acc[k, 2] += mass[c] * df * dz
                pot[c] -= mass[k] * dp
                pot[k] -= mass[c] * dp


def removal_change(pos, mass, h_old, h_new, changed, gone_pos, gone_mass, gone_h, kid: int,
                   acc, pot, G: float = 1.0, tree=None) -> None:
    """Bring the softened self-gravity acc (N, 3) and phi (N,) of the particles left after
    some were removed up to date, exactly (Price & Monaghan 2007 eq. 13's pair law, as
    direct_gravity): add back each removed particle's pair pull (``gone_pos``, ``gone_mass``,
    ``gone_h``: their state in the pass that summed it, with the others' ``h_old``), and
    for every pair with a particle of ``changed`` (int indices: those whose h went from
    h_old to h_new) the change of its pair force and potential, which vanishes beyond 2h of
    both. O(N (n_gone + n_changed)); each prange iteration writes only its own i. With
    ``tree`` (a hybrid.tree.kdtree.Tree of these positions) the changed pairs are found on
    it instead, O(N n_gone + n_changed N_ngb): the same pairs, summed in another order.

    What a sink's swallow does to the tree's forces (hybrid.gravity.self_gravity): the
    result differs from a new walk by the walk's own error on the removed particles' pull."""
    n = pos.shape[0]
    changed = np.ascontiguousarray(changed, np.int64)
    is_changed = np.zeros(n, np.bool_)
    is_changed[changed] = True
    d_acc, d_pot = np.zeros((n, 3)), np.zeros(n)
    pos = np.ascontiguousarray(pos, np.float64)
    mass = np.ascontiguousarray(mass, np.float64)
    h_old = np.ascontiguousarray(h_old, np.float64)
    h_new = np.ascontiguousarray(h_new, np.float64)
    # the gone particles' pull, with the softenings of the pass that summed it
    _gone_pull(pos, h_old, np.ascontiguousarray(gone_pos, np.float64).reshape(-1, 3),
               np.ascontiguousarray(gone_mass, np.float64),
               np.ascontiguousarray(gone_h, np.float64), int(kid), d_acc, d_pot)
    if tree is not None:
        radius = 2.0 * np.maximum(h_old, h_new)
        rmax = node_hmax(tree.perm, tree.start, tree.end, tree.left, tree.right, radius)
        _changed_pairs(pos, np.ascontiguousarray(mass, np.float64), h_old, h_new, changed,
                       is_changed, radius, rmax, tree.perm, tree.start, tree.end, tree.left,
                       tree.right, tree.lo, tree.hi, int(kid), d_acc, d_pot)
        acc += G * d_acc
        pot += G * d_pot
        return
    _removal_change(pos, mass, h_old, h_new, changed, is_changed, int(kid), d_acc, d_pot)
    acc += G * d_acc
    pot += G * d_pot

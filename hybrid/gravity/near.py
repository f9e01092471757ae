"""Switched short-range self-gravity of a subset of particles: the fast part of the Bridge's
self-gravity split (hybrid.driver).

The r-RESPA split of a pair force (Tuckerman, Berne & Martyna 1992, J. Chem. Phys. 97, 1990;
the distance-switched form of Humphreys, Friesner & Berne 1994, J. Phys. Chem. 98, 6885):

    F_ij = S(r_ij) F_ij + (1 - S(r_ij)) F_ij,

with S = 1 for r <= R, S = 0 for r >= 2R and the quintic smoothstep in between, so both
parts are twice continuously differentiable along the orbits and the slow remainder varies
only as fast as the pairs cross the switching shell. Here F_ij is the kernel-softened pair
force of hybrid.kernels.pair_force_factor (the tree's own near-field pair, Price & Monaghan
2007 eq. 13). The fast part is summed for every pair with at least one particle of the subset
(``members``), both sides, so it is antisymmetric pair by pair and momentum is conserved to
round-off; the Bridge takes it from the tree's total at the same state, leaving the slow
part (the far field, and the tree's error) on the long step (hybrid.bridge).

Why: gas orbiting deep inside a point mass's softening takes the coupling substeps, but its
self-gravity (from the gas orbiting with it) changes along that orbit; kicked only on the long
step it was sampled ~1.4 rad of orbit apart, and the energy drifted (2e-4 of E per 0.3
t_unit on the thesis scene's late cloud, docs/log/2026-12-14-performance.md).

The members are split into a fixed number of work items (hybrid.parallel.SUBSET_ITEMS), each
summing into its own arrays, added in item order: the result does not depend on the number
of threads.
"""
from __future__ import annotations

import math

import numba as nb
import numpy as np

from hybrid.kernels import pair_force_factor
from hybrid.parallel import SUBSET_ITEMS, add_items, item_range
from hybrid.tree.neighbours import gather_box

__all__ = ["switch", "subset_near_gravity"]

_STACK = 128


@nb.njit(cache=True, inline="always")
def switch(r: float, r_in: float, r_out: float) -> float:
    """S(r): 1 inside r_in, 0 outside r_out, 1 - (10 x^3 - 15 x^4 + 6 x^5) between
    (x = (r - r_in) / (r_out - r_in); S, S' and S'' continuous)."""
    if r <= r_in:
        return 1.0
    if r >= r_out:
        return 0.0
    x = (r - r_in) / (r_out - r_in)
    return 1.0 - x * x * x * (10.0 + x * (-15.0 + 6.0 * x))


@nb.njit(cache=True, parallel=True)
def _near(pos, mass, h, kid, members, r_in, perm, start, end, left, right, lo, hi, box,
          acc_p):
    nm = members.shape[0]
    n_items = acc_p.shape[0]
    no_radii = np.zeros(1)
    for t in nb.prange(n_items):
        acc = acc_p[t]
        acc[:] = 0.0
        stack = np.empty(_STACK, np.int64)
        cand = np.empty(64, np.int64)
        lo_q, hi_q = item_range(t, nm, n_items)
        for q in range(lo_q, hi_q):
            i = members[q]
            ri = r_in[i]
            r_out2 = 4.0 * ri * ri
            xi, yi, zi = pos[i, 0], pos[i, 1], pos[i, 2]
            ax = ay = az = 0.0
            # the leaves within the switch-off radius 2 R_i of the member
            cand, nc = gather_box((xi, yi, zi), (0.0, 0.0, 0.0), 2.0 * ri, False, no_radii,
                                  left, right, lo, hi, box, cand, stack)
            for c in range(nc):
                node = cand[c]
                for k in range(start[node], end[node]):
                    j = perm[k]
                    # a pair's radius is the larger of its two (0 for a non-member), and the
                    # particle with that radius sums it (the lower index on a tie): once
                    if j == i or r_in[j] > ri or (r_in[j] == ri and j < i):
                        continue
                    dx = xi - pos[j, 0]
                    dy = yi - pos[j, 1]
                    dz = zi - pos[j, 2]
                    r2 = dx * dx + dy * dy + dz * dz
                    if r2 >= r_out2:
                        continue
                    r = math.sqrt(r2)
                    f = switch(r, ri, 2.0 * ri) * pair_force_factor(r, h[i], h[j], kid)
                    ax -= mass[j] * f * dx
                    ay -= mass[j] * f * dy
                    az -= mass[j] * f * dz
                    acc[j, 0] += mass[i] * f * dx
                    acc[j, 1] += mass[i] * f * dy
                    acc[j, 2] += mass[i] * f * dz
            acc[i, 0] += ax
            acc[i, 1] += ay
            acc[i, 2] += az


def subset_near_gravity(tree, members, r_in, pos, mass, h, kid: int, acc,
                        G: float = 1.0, exclude=None) -> None:
    """Add G sum_ij S(r_ij; R_ij, 2 R_ij) F_ij to acc (N, 3) for every pair with at least one
    particle in ``members`` (int indices), none in ``exclude`` (int indices or None) and
    r_ij < 2 R_ij, both sides. ``r_in`` (N,) holds each member's switching radius (> 0; the
    value at other particles is ignored) and the pair uses R_ij = the larger of its members'
    radii. ``tree`` is a hybrid.tree.Tree whose boxes bound the current positions (built or
    refitted on them); open boundaries. With ``exclude`` the particles of the faster levels
    of the Bridge's split (hybrid.bridge): a member's pairs with them are theirs."""
    members = np.ascontiguousarray(members, np.int64)
    n = pos.shape[0]
    if members.size == 0:
        return
    radius = np.zeros(n)
    radius[members] = r_in[members]
    if not np.all(radius[members] > 0.0):
        raise ValueError("every member needs a switching radius r_in > 0")
    if exclude is not None:
        # an infinite radius: the kernel leaves the pair to the excluded particle, which
        # is not a member here, so no one sums it
        radius[exclude] = np.inf
    n_items = max(1, min(SUBSET_ITEMS, members.size))
    acc_p = np.empty((n_items, n, 3))   # (zeroed by their items)
    _near(pos, mass, h, int(kid), members, radius, tree.perm, tree.start, tree.end,
          tree.left, tree.right, tree.lo, tree.hi, np.zeros(3), acc_p)
    if G != 1.0:
        acc_p *= G
    add_items(acc_p, acc)

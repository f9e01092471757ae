"""Neighbour lists from the k-d tree, in compressed-row (CSR) form.

``neighbour_lists`` finds, for each particle i, every j with |r_ij| < max(R_i, R_j*sym) where
R_i = radius[i] and, in the symmetric mode used by the force loop, R_j = radius[j] is read
through the per-node maximum (so that j is found when i lies inside j's kernel). Two passes
over the tree: count, prefix sum, fill. Each prange iteration writes only its own row, so
the lists are identical for any thread count. Periodic boxes use the minimum image
(``box[d] > 0`` is the period along d; 0 means open).
"""
from __future__ import annotations

import numba as nb
import numpy as np

from hybrid.sph.tree import Tree, node_hmax

__all__ = ["neighbour_lists", "periodic_delta"]


@nb.njit(cache=True, inline="always")
def periodic_delta(dx: float, period: float) -> float:
    """Minimum-image separation along one axis (period 0: open)."""
    if period > 0.0:
        if dx > 0.5 * period:
            dx -= period
        elif dx < -0.5 * period:
            dx += period
    return dx


@nb.njit(cache=True, inline="always")
def _box_dist2(x, y, z, lo, hi, node, box):
    d2 = 0.0
    for d in range(3):
        c = 0.5 * (lo[node, d] + hi[node, d])
        half = 0.5 * (hi[node, d] - lo[node, d])
        xd = x if d == 0 else (y if d == 1 else z)
        dx = abs(periodic_delta(xd - c, box[d])) - half
        if dx > 0.0:
            d2 += dx * dx
    return d2


@nb.njit(cache=True)
def _walk(i, pos, radius, symmetric, hmax_node, perm, start, end, left, right, lo, hi, box,
          out, write):
    """Count (write=False) or store (write=True, into out) the neighbours of i."""
    x, y, z = pos[i, 0], pos[i, 1], pos[i, 2]
    ri = radius[i]
    stack = np.empty(128, np.int64)
    sp = 1
    stack[0] = 0
    count = 0
    while sp > 0:
        sp -= 1
        node = stack[sp]
        reach = ri
        if symmetric and hmax_node[node] > reach:
            reach = hmax_node[node]
        if _box_dist2(x, y, z, lo, hi, node, box) >= reach * reach:
            continue
        if left[node] >= 0:
            stack[sp] = right[node]
            stack[sp + 1] = left[node]
            sp += 2
            continue
        for k in range(start[node], end[node]):
            j = perm[k]
            dx = periodic_delta(pos[j, 0] - x, box[0])
            dy = periodic_delta(pos[j, 1] - y, box[1])
            dz = periodic_delta(pos[j, 2] - z, box[2])
            r2 = dx * dx + dy * dy + dz * dz
            rr = ri
            if symmetric and radius[j] > rr:
                rr = radius[j]
            if r2 < rr * rr:
                if write:
                    out[count] = j
                count += 1
    return count


@nb.njit(cache=True, parallel=True)
def _lists(pos, radius, symmetric, hmax_node, perm, start, end, left, right, lo, hi, box):
    n = pos.shape[0]
    counts = np.empty(n, np.int64)
    dummy = np.empty(0, np.int64)
    for i in nb.prange(n):
        counts[i] = _walk(i, pos, radius, symmetric, hmax_node, perm, start, end, left,
                          right, lo, hi, box, dummy, False)
    offsets = np.empty(n + 1, np.int64)
    offsets[0] = 0
    for i in range(n):
        offsets[i + 1] = offsets[i] + counts[i]
    flat = np.empty(offsets[n], np.int64)
    for i in nb.prange(n):
        _walk(i, pos, radius, symmetric, hmax_node, perm, start, end, left, right, lo, hi,
              box, flat[offsets[i]:offsets[i + 1]], True)
    return offsets, flat


def neighbour_lists(tree: Tree, pos, radius, box=None, symmetric=False):
    """CSR neighbour lists (offsets (N+1,), flat indices) of all j within radius.

    radius: (N,) search radius per particle (2h for the kernel support). symmetric=True also
    includes j whose own radius reaches i. i itself is included (r = 0).
    """
    box = np.zeros(3) if box is None else np.asarray(box, dtype=np.float64)
    radius = np.ascontiguousarray(radius, dtype=np.float64)
    hm = node_hmax(tree.perm, tree.start, tree.end, tree.left, tree.right, radius) \
        if symmetric else np.zeros(tree.n_nodes)
    return _lists(pos, radius, symmetric, hm, tree.perm, tree.start, tree.end, tree.left,
                  tree.right, tree.lo, tree.hi, box)

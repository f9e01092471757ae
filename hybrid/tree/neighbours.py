"""Neighbour search on the k-d tree, one walk per leaf (bucket) of particles.

A leaf holds at most LEAF particles that are close together, so its particles share almost
all their neighbours: the tree is walked once per leaf, collecting every leaf node whose box
comes within the leaf's largest search radius of the leaf's box (Barnes 1990's grouped walk;
Gadget and Phantom search by cells the same way). Each particle of the leaf then tests the
shared candidate nodes against its own sphere (point-to-box distance) and only then their
particles. This does ~LEAF times fewer node visits than a walk per particle, and (measured on
the Sedov lattice, 58 neighbours) cuts the distance tests per particle from ~580 candidate
particles to ~70 nodes plus the particles of the nodes its sphere touches.

In the symmetric mode (force loops), j is also a neighbour of i when i lies inside j's radius;
the walk then opens a node when it comes within max(R_leaf, R_max(node)), where R_max(node) is
the largest radius in the node (``node_hmax``).

The SPH passes (density, forces) use ``leaf_candidates`` directly and never store lists;
``neighbour_lists`` builds compressed-row (CSR) lists for other users (tests, analysis). Each
leaf writes only its own particles' rows, and the candidate order is fixed by the walk, so the
results are identical for any thread count. Periodic boxes use the minimum image
(``box[d] > 0`` is the period along d; 0 means open).
"""
from __future__ import annotations

import numba as nb
import numpy as np

from hybrid.tree.kdtree import Tree, node_hmax

__all__ = ["neighbour_lists", "periodic_delta", "point_node_dist2", "leaf_candidates",
           "box_candidates", "gather", "gather_box", "leaf_nodes", "CHUNK_LEAVES"]

# Leaves per parallel work item: buffers are allocated once per chunk, not per leaf.
CHUNK_LEAVES = 32
# Tree depth bound for the walk stack (the k-d tree of 1e9 particles is ~30 deep).
_STACK = 128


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
def _box_node_dist2(c, w, lo, hi, node, box):
    """Squared distance between the box of centre c and half-widths w (3-tuples; a point
    has w = 0) and the bounding box of node (minimum image)."""
    d2 = 0.0
    for d in range(3):
        gap = (abs(periodic_delta(c[d] - 0.5 * (lo[node, d] + hi[node, d]), box[d])) - w[d]
               - 0.5 * (hi[node, d] - lo[node, d]))
        if gap > 0.0:
            d2 += gap * gap
    return d2


@nb.njit(cache=True, inline="always")
def point_node_dist2(x, y, z, lo, hi, node, box):
    """Squared distance from the point (x, y, z) to the bounding box of node (minimum image):
    a box of zero width."""
    return _box_node_dist2((x, y, z), (0.0, 0.0, 0.0), lo, hi, node, box)


@nb.njit(cache=True)
def box_candidates(c, w, reach, symmetric, rmax_node, left, right, lo, hi, box, cand, stack):
    """Leaf nodes within reach of the box of centre c and half-widths w (3-tuples; a point
    has w = (0, 0, 0)), or within max(reach, rmax_node[node]) when symmetric. Stores up to
    cand.shape[0] of them in cand and returns how many there are; a caller seeing a larger
    count grows cand and repeats."""
    cap = cand.shape[0]
    count = 0
    sp = 1
    stack[0] = 0
    while sp > 0:
        sp -= 1
        node = stack[sp]
        r = reach
        if symmetric and rmax_node[node] > r:
            r = rmax_node[node]
        if _box_node_dist2(c, w, lo, hi, node, box) >= r * r:
            continue
        if left[node] >= 0:
            stack[sp] = right[node]
            stack[sp + 1] = left[node]
            sp += 2
            continue
        if count < cap:
            cand[count] = node
        count += 1
    return count


@nb.njit(cache=True)
def _leaf_box(leaf, lo, hi):
    """Centre and half-widths (3-tuples) of node ``leaf``'s bounding box."""
    c = (0.5 * (lo[leaf, 0] + hi[leaf, 0]), 0.5 * (lo[leaf, 1] + hi[leaf, 1]),
         0.5 * (lo[leaf, 2] + hi[leaf, 2]))
    w = (0.5 * (hi[leaf, 0] - lo[leaf, 0]), 0.5 * (hi[leaf, 1] - lo[leaf, 1]),
         0.5 * (hi[leaf, 2] - lo[leaf, 2]))
    return c, w


@nb.njit(cache=True, inline="always")
def leaf_candidates(leaf, reach, symmetric, rmax_node, left, right, lo, hi, box, cand, stack):
    """Leaf nodes within reach of the box of node ``leaf`` (within max(reach,
    rmax_node[node]) when symmetric): box_candidates on the leaf's box."""
    c, w = _leaf_box(leaf, lo, hi)
    return box_candidates(c, w, reach, symmetric, rmax_node, left, right, lo, hi, box, cand,
                          stack)


@nb.njit(cache=True, inline="always")
def gather_box(c, w, reach, symmetric, rmax_node, left, right, lo, hi, box, cand, stack):
    """box_candidates with the buffer grown as needed: returns (cand, count)."""
    nc = box_candidates(c, w, reach, symmetric, rmax_node, left, right, lo, hi, box, cand,
                        stack)
    if nc > cand.shape[0]:
        cand = np.empty(2 * nc, np.int64)
        nc = box_candidates(c, w, reach, symmetric, rmax_node, left, right, lo, hi, box,
                            cand, stack)
    return cand, nc


@nb.njit(cache=True, inline="always")
def gather(leaf, reach, symmetric, rmax_node, left, right, lo, hi, box, cand, stack):
    """leaf_candidates with the buffer grown as needed: returns (cand, count)."""
    c, w = _leaf_box(leaf, lo, hi)
    return gather_box(c, w, reach, symmetric, rmax_node, left, right, lo, hi, box, cand,
                      stack)


def leaf_nodes(tree: Tree) -> np.ndarray:
    """Indices of the tree's leaves, in tree (spatial) order (computed by build_tree)."""
    return tree.leaves


@nb.njit(cache=True, parallel=True)
def _lists(pos, radius, symmetric, rmax_node, leaves, perm, start, end, left, right, lo, hi,
           box):
    n = pos.shape[0]
    nl = leaves.shape[0]
    n_chunks = (nl + CHUNK_LEAVES - 1) // CHUNK_LEAVES
    counts = np.zeros(n, np.int64)
    offsets = np.zeros(n + 1, np.int64)
    flat = np.empty(0, np.int64)
    for write in range(2):
        if write == 1:
            for i in range(n):
                offsets[i + 1] = offsets[i] + counts[i]
            flat = np.empty(offsets[n], np.int64)
        for c in nb.prange(n_chunks):
            cand = np.empty(256, np.int64)
            stack = np.empty(_STACK, np.int64)
            for li in range(c * CHUNK_LEAVES, min(nl, (c + 1) * CHUNK_LEAVES)):
                leaf = leaves[li]
                reach = 0.0
                for k in range(start[leaf], end[leaf]):
                    reach = max(reach, radius[perm[k]])
                cand, nc = gather(leaf, reach, symmetric, rmax_node, left, right, lo, hi, box,
                                  cand, stack)
                for k in range(start[leaf], end[leaf]):
                    i = perm[k]
                    x, y, z = pos[i, 0], pos[i, 1], pos[i, 2]
                    ri = radius[i]
                    m = 0
                    for q in range(nc):
                        node = cand[q]
                        rn = ri
                        if symmetric and rmax_node[node] > rn:
                            rn = rmax_node[node]
                        if point_node_dist2(x, y, z, lo, hi, node, box) >= rn * rn:
                            continue
                        for kk in range(start[node], end[node]):
                            j = perm[kk]
                            dx = periodic_delta(pos[j, 0] - x, box[0])
                            dy = periodic_delta(pos[j, 1] - y, box[1])
                            dz = periodic_delta(pos[j, 2] - z, box[2])
                            rr = ri
                            if symmetric and radius[j] > rr:
                                rr = radius[j]
                            if dx * dx + dy * dy + dz * dz < rr * rr:
                                if write == 1:
                                    flat[offsets[i] + m] = j
                                m += 1
                    counts[i] = m
    return offsets, flat


def neighbour_lists(tree: Tree, pos, radius, box=None, symmetric=False):
    """CSR neighbour lists (offsets (N+1,), flat indices) of all j within radius.

    radius: (N,) search radius per particle (2h for the kernel support). symmetric=True also
    includes j whose own radius reaches i. i itself is included (r = 0).
    """
    box = np.zeros(3) if box is None else np.asarray(box, dtype=np.float64)
    radius = np.ascontiguousarray(radius, dtype=np.float64)
    rm = node_hmax(tree.perm, tree.start, tree.end, tree.left, tree.right, radius) \
        if symmetric else np.zeros(tree.n_nodes)
    return _lists(pos, radius, symmetric, rm, leaf_nodes(tree), tree.perm, tree.start,
                  tree.end, tree.left, tree.right, tree.lo, tree.hi, box)

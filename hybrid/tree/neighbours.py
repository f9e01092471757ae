"""Neighbour search on the k-d tree, one walk per leaf (bucket) of particles.

A leaf holds at most LEAF particles that are close together, so its particles share almost
all their neighbours: the tree is walked once per leaf, collecting every leaf node whose box
comes within the leaf's largest search radius of the leaf's box (Barnes 1990's grouped walk;
Gadget and Phantom search by cells the same way). This does ~LEAF times fewer node visits
than a walk per particle. Two ways to use the candidates:

* the density pass stages them (``stage_candidates``): the candidates' particles within reach
  of the leaf's box are copied once per leaf into contiguous buffers, one period image per
  node, and each particle of the leaf runs one vectorisable distance loop over them
  (``staged_dist2``; on the Sedov lattice with 58 neighbours a leaf's ~49 candidate nodes
  hold ~590 particles, 81 of them inside a particle's search radius);
* the force passes' tree walks test each candidate node against the particle's own sphere
  (point-to-box distance) and only then its particles.

In the symmetric mode (force loops), j is also a neighbour of i when i lies inside j's radius;
the walk then opens a node when it comes within max(R_leaf, R_max(node)), where R_max(node) is
the largest radius in the node (``node_hmax``).

The SPH passes (density, forces) use the candidates directly and never store lists (the
density pass hands its gather rows to the force pass itself, hybrid.sph.hydro);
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
           "box_candidates", "gather", "gather_box", "leaf_nodes", "CHUNK_LEAVES",
           "stage_candidates", "stage_capacity", "staged_dist2"]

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
def is_periodic(box) -> bool:
    """Whether any axis of box (the periods; 0 for an open axis) wraps."""
    return box[0] > 0.0 or box[1] > 0.0 or box[2] > 0.0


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


@nb.njit(cache=True, inline="always")
def _image_shift(d, period):
    """The multiple of the period (0 or +-period) that brings the separation d within half a
    period of 0 (period 0: open, no shift)."""
    if period > 0.0:
        if d > 0.5 * period:
            return period
        if d < -0.5 * period:
            return -period
    return 0.0


@nb.njit(cache=True)
def stage_capacity(cand, nc, start, end):
    """How many particles the candidate nodes cand[:nc] hold (the staging buffer's need)."""
    n = 0
    for q in range(nc):
        n += end[cand[q]] - start[cand[q]]
    return n


@nb.njit(cache=True, inline="always")
def stage_candidates(leaf, reach, cand, nc, pos, perm, ordered, start, end, lo, hi, box,
                     bpos, bsh, bidx):
    """Copy the particles of one leaf's candidate nodes (``gather``) that lie within reach of
    the leaf's box into contiguous buffers: bpos (3, >= n) their positions, bsh (3, >= n)
    their period shifts (periodic boxes only: in an open box every shift is 0, and neither
    this nor staged_dist2 touches bsh), bidx (>= n) their rows of ``pos``, in the
    candidates' order.
    Returns (n, wrap). A particle i of the leaf is then at (bpos[:, p] - x_i) - bsh[:, p]
    from staged particle p: periodic_delta(pos_j - x_i) to the bit, so the pair lists of the
    density pass and the force pass's test on them agree on every pair.

    ``ordered``: pos is in tree order (row k the particle at tree slot k, ``pos[perm]`` of the
    caller's array), so each node's particles are read as one contiguous run instead of
    gathered through perm (the density pass over all particles: its staging 12.8 -> 9.2 ms,
    thesis scene N = 2e4, cubic spline with 40 neighbours, one thread, 2026-12-22); the
    caller's index of staged particle p is then perm[bidx[p]]. Otherwise pos is the caller's
    array and bidx[p] its index.

    wrap False: each node's particles take the one period image that puts the
    node's centre nearest the leaf's, and that is every pair's minimum image within reach
    (along every periodic axis the two boxes' half-widths plus reach are under half a period:
    a pair closer than reach in the shifted coordinates is then closer than in any other
    image, and no pair within reach is missed). wrap True (kernels near half the box): no
    shift, and the callers take the minimum image per pair (periodic_delta).

    The per-particle distance tests then run over one short contiguous array (no index
    gather, no per-node test, no per-pair minimum image): the density pass's search 360 ->
    ~130 ms on Sedov 97k (cubic, 58 neighbours, one thread, 2026-12-18). Open boxes: shift 0,
    every coordinate the particle's own, so distances are those of pos to the bit."""
    lcx = 0.5 * (lo[leaf, 0] + hi[leaf, 0])
    lcy = 0.5 * (lo[leaf, 1] + hi[leaf, 1])
    lcz = 0.5 * (lo[leaf, 2] + hi[leaf, 2])
    lwx = 0.5 * (hi[leaf, 0] - lo[leaf, 0])
    lwy = 0.5 * (hi[leaf, 1] - lo[leaf, 1])
    lwz = 0.5 * (hi[leaf, 2] - lo[leaf, 2])
    wrap = False
    for q in range(nc):
        node = cand[q]
        if ((box[0] > 0.0 and lwx + 0.5 * (hi[node, 0] - lo[node, 0]) + reach >= 0.5 * box[0])
                or (box[1] > 0.0
                    and lwy + 0.5 * (hi[node, 1] - lo[node, 1]) + reach >= 0.5 * box[1])
                or (box[2] > 0.0
                    and lwz + 0.5 * (hi[node, 2] - lo[node, 2]) + reach >= 0.5 * box[2])):
            wrap = True
    r2 = reach * reach
    periodic = is_periodic(box)
    m = 0
    for q in range(nc):
        node = cand[q]
        sx = sy = sz = 0.0
        if not wrap:
            sx = _image_shift(0.5 * (lo[node, 0] + hi[node, 0]) - lcx, box[0])
            sy = _image_shift(0.5 * (lo[node, 1] + hi[node, 1]) - lcy, box[1])
            sz = _image_shift(0.5 * (lo[node, 2] + hi[node, 2]) - lcz, box[2])
        for kk in range(start[node], end[node]):
            j = kk if ordered else perm[kk]
            dx = (pos[j, 0] - lcx) - sx
            dy = (pos[j, 1] - lcy) - sy
            dz = (pos[j, 2] - lcz) - sz
            if wrap:
                dx = periodic_delta(dx, box[0])
                dy = periodic_delta(dy, box[1])
                dz = periodic_delta(dz, box[2])
            gx = max(abs(dx) - lwx, 0.0)
            gy = max(abs(dy) - lwy, 0.0)
            gz = max(abs(dz) - lwz, 0.0)
            # written always, kept when within reach of the leaf: no unpredictable branch
            bpos[0, m] = pos[j, 0]
            bpos[1, m] = pos[j, 1]
            bpos[2, m] = pos[j, 2]
            if periodic:  # open boxes: no shifts stored, none read (staged_dist2)
                bsh[0, m] = sx
                bsh[1, m] = sy
                bsh[2, m] = sz
            bidx[m] = j
            m += gx * gx + gy * gy + gz * gz < r2
    return m, wrap


@nb.njit(cache=True, inline="always")
def staged_dist2(x, y, z, bpos, bsh, m, wrap, box, out):
    """out[:m] = squared distances from (x, y, z) to the staged particles (stage_candidates;
    minimum image per pair when wrap). One loop over contiguous arrays, which the compiler
    vectorises when wrap is False."""
    if wrap:
        for p in range(m):
            dx = periodic_delta(bpos[0, p] - x, box[0])
            dy = periodic_delta(bpos[1, p] - y, box[1])
            dz = periodic_delta(bpos[2, p] - z, box[2])
            out[p] = dx * dx + dy * dy + dz * dz
    elif is_periodic(box):
        for p in range(m):
            dx = (bpos[0, p] - x) - bsh[0, p]
            dy = (bpos[1, p] - y) - bsh[1, p]
            dz = (bpos[2, p] - z) - bsh[2, p]
            out[p] = dx * dx + dy * dy + dz * dz
    else:  # open box: the shifts are 0 and not stored
        for p in range(m):
            dx = bpos[0, p] - x
            dy = bpos[1, p] - y
            dz = bpos[2, p] - z
            out[p] = dx * dx + dy * dy + dz * dz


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

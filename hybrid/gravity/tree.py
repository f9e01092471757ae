"""Barnes-Hut gravity (Barnes & Hut 1986) on the SPH k-d tree, kernel-softened.

Node moments are built bottom-up on the tree of hybrid.tree: mass, centre of mass,
the traceless quadrupole Q_ab = sum m (3 x_a x_b - r^2 delta_ab) about the centre of mass
(shifted to the parent by the parallel-axis rule), the largest h, and b_max, the largest
distance from the centre of mass to a corner of the node's box.

The walk is done once per group (Barnes 1990): the largest nodes of <= GROUP = 2 LEAF
particles (hybrid.tree; ~20 on average, which is faster and more accurate than walking
each leaf, hybrid/tree/kdtree.py). A node is accepted for the whole group when it passes the
opening criterion (below) at d_min, the distance from its centre of mass to the group's
box, and d_min exceeds both kernel radii 2 h_max (the group's and the node's). A pair at
(1 - theta) d_min < r_ij < d_min within a kernel can still sit in an accepted node.
Softening, two ways:

* with the SPH pair lists (``pairs``, what a run uses; _walk_lists): the walk sums the
  group's accepted nodes and near particles in float32 (below), the near particles as
  Newtonian point masses with the separation clamped from below at the target's own h
  (r -> max(r, h_i)); then every pair closer than 2 max(h_i, h_j) gets the difference
  between the kernel-softened pair force and that clamped Newtonian one added exactly, in
  float64, pair by pair, from the lists of the SPH density pass (the way Phantom adds the
  short-range softening in its neighbour loop). A node is accepted only if its box also
  lies farther than the group's largest h from the group's box, so the clamp never applies
  within a multipole and the difference is always the right one;
* without (a run's first pass, whose lists are not yet complete; _walk): float64
  throughout, and the near pairs test the softening themselves, with Barnes 1990's
  per-particle refinement of the near leaves (the pairs inside accepted nodes are taken as
  Newtonian).

Precision of the pair-list walk: the group's far nodes and near particles are copied as
float32 offsets from the group's centre of mass (the offsets taken in float64, so their
precision does not depend on the distance from the origin), and each particle's sums run in
float32: eight lanes to an AVX2 vector instead of four, single-precision square roots and
divisions. Each term then carries ~6e-8 of its size: on tests/unit/test_gravity.py's star at
theta = 0 the walk is within 6e-6 (max) and 7e-8 (median) of the same sums in float64,
relative to the sum of the terms' sizes, far below the tree's own error at theta 0.5
(median 1e-4 of |a| with the relative criterion). The clamp keeps float32 from having to
cancel a close pair's large Newtonian term against its softened one. Thesis star, N = 2e4,
cubic spline 40, two threads, 2026-12-18: walk and pair softening 124 -> ~80 ms (float32
sums 2.5x the float64 rate; the near leaves copied from a tree-ordered array instead of
gathered through perm); docs/log/2026-12-18-float32-walk.md.

The opening criterion is one of

* geometric: b_max < theta d_min (the Salmon & Warren 1994 form of the opening angle, safe
  when the centre of mass sits in a corner);
* relative: G M b_max^3 / d_min^5 < alpha |a_ref| and b_max < theta d_min. The left side
  is the size of the first term a quadrupole expansion drops (the octupole), so each node's
  error is held to a fraction alpha of the group's acceleration |a_ref| (the smallest of its
  particles' |a| on the last pass): Springel 2005 (MNRAS 364, 1105) eq. 18, the relative
  criterion of Gadget-2, written for its monopole error M l^2 / r^4, here one order higher.
  Near a star's centre (|a| -> 0) it opens more than the angle alone. The angle stays as a
  cap: where |a| is large (gas piled deep in a point mass's well, whose own self-gravity is
  strong) the relative test alone accepts nodes the angle rejects, and their force error,
  small against that gas's |a|, does work on it as it orbits fast: in the thesis
  encounter's disrupted phase (N = 1e4, t = 20..21) the energy changed by -2.9e-5 with the
  relative test alone at alpha 3e-4, -3.0e-6 with theta 0.5 alone and -2.4e-6 with both
  (benchmarks/accuracy/criterion_drift.py, 2026-12-17). theta >= 1 gives the relative
  test alone (with b_max < d_min, outside which the expansion does not converge).

Accepted nodes act on each particle through

    phi = -G [M / r + r.Q.r / (2 r^5)],   a = -G M r / r^3 + G [Q.r / r^5 - 5/2 (r.Q.r) r / r^7]

(r from the node's centre of mass to the particle); the particles of leaves that are not
accepted interact directly (with the pair softening of hybrid.kernels). Each group
writes only its own particles, the softening pairs are summed by a fixed number of work
items into their own arrays (added in item order), and the order of every sum is fixed by
the walk, so results do not depend on the thread count.
"""
from __future__ import annotations

import math

import numba as nb
import numpy as np

from hybrid.kernels import pair_force_factor, pair_potential_factor, softened_factors
from hybrid.parallel import PASS_ITEMS, add_items, item_range
from hybrid.tree.neighbours import CHUNK_LEAVES, point_node_dist2

__all__ = ["tree_gravity", "node_moments"]


@nb.njit(cache=True)
def node_moments(pos, mass, h, perm, start, end, left, right, lo, hi):
    """(mass (M,), com (M, 3), quad (M, 6) as xx, xy, xz, yy, yz, zz, hmax (M,), bmax (M,))."""
    m = start.shape[0]
    mn = np.zeros(m)
    com = np.zeros((m, 3))
    quad = np.zeros((m, 6))
    hmax = np.zeros(m)
    bmax = np.zeros(m)
    for node in range(m - 1, -1, -1):  # children are numbered after their parent
        if left[node] < 0:
            mt = 0.0
            cx = cy = cz = 0.0
            hm = 0.0
            for k in range(start[node], end[node]):
                p = perm[k]
                mt += mass[p]
                cx += mass[p] * pos[p, 0]
                cy += mass[p] * pos[p, 1]
                cz += mass[p] * pos[p, 2]
                hm = max(hm, h[p])
            cx /= mt
            cy /= mt
            cz /= mt
            for k in range(start[node], end[node]):
                p = perm[k]
                x = pos[p, 0] - cx
                y = pos[p, 1] - cy
                z = pos[p, 2] - cz
                _add_quad(quad, node, mass[p], x, y, z)
        else:
            a, b = left[node], right[node]
            mt = mn[a] + mn[b]
            cx = (mn[a] * com[a, 0] + mn[b] * com[b, 0]) / mt
            cy = (mn[a] * com[a, 1] + mn[b] * com[b, 1]) / mt
            cz = (mn[a] * com[a, 2] + mn[b] * com[b, 2]) / mt
            hm = max(hmax[a], hmax[b])
            for c in (a, b):
                for q in range(6):
                    quad[node, q] += quad[c, q]
                _add_quad(quad, node, mn[c], com[c, 0] - cx, com[c, 1] - cy, com[c, 2] - cz)
        mn[node] = mt
        com[node, 0], com[node, 1], com[node, 2] = cx, cy, cz
        hmax[node] = hm
        b2 = 0.0
        for d in range(3):
            e = max(hi[node, d] - com[node, d], com[node, d] - lo[node, d])
            b2 += e * e
        bmax[node] = math.sqrt(b2)
    return mn, com, quad, hmax, bmax


@nb.njit(cache=True, inline="always")
def _add_quad(quad, node, m, x, y, z):
    r2 = x * x + y * y + z * z
    quad[node, 0] += m * (3.0 * x * x - r2)
    quad[node, 1] += m * 3.0 * x * y
    quad[node, 2] += m * 3.0 * x * z
    quad[node, 3] += m * (3.0 * y * y - r2)
    quad[node, 4] += m * 3.0 * y * z
    quad[node, 5] += m * (3.0 * z * z - r2)


@nb.njit(cache=True, inline="always")
def _accept(node, d2, soft, theta, alpha, a_ref, mn, bmax):
    """The opening test of a node at squared distance d2 (see the module docstring): the
    angle theta, and with alpha > 0 also the relative criterion with reference acceleration
    a_ref; soft is the larger kernel radius involved."""
    if d2 <= soft * soft:
        return False
    b2 = bmax[node] * bmax[node]
    # the relative test's cap is at most b_max < d_min (outside the node's sphere, where the
    # expansion converges) whatever the angle
    cap = min(theta, 1.0) if alpha > 0.0 else theta
    if b2 >= cap * cap * d2:
        return False
    if alpha > 0.0:
        # (M b^3)^2 < (alpha |a| d^5)^2, no square roots
        mb3 = mn[node] * b2 * bmax[node]
        ad = alpha * a_ref * d2 * d2
        return mb3 * mb3 < ad * ad * d2
    return True


@nb.njit(cache=True, inline="always")
def _box_gap2(lo, hi, a, b):
    """Squared distance between the bounding boxes of nodes a and b (0 where they touch)."""
    d2 = 0.0
    for d in range(3):
        gap = max(lo[a, d] - hi[b, d], lo[b, d] - hi[a, d])
        if gap > 0.0:
            d2 += gap * gap
    return d2


@nb.njit(cache=True)
def _interaction_lists(group, theta, alpha, a_group, h_group, left, right, lo, hi, mn, com, hmax,
                       bmax, far, near, stack, box0, clamped):
    """Fill far (accepted nodes) and near (leaves to sum directly) for one group; returns
    (n_far, n_near), which may exceed the buffers (the caller grows them and repeats).
    A node must lie outside both kernel radii from the group, d_min > 2 h_max (the group's
    and the node's). With clamped (the pair-list walk, _walk_lists) its box must also lie
    beyond the group's largest h of the group's box, so that no particle it holds is within
    the clamp radius (h_i) of _near_point_masses32 of any particle of the group (d_min is
    from the node's centre of mass; its box can reach closer)."""
    nf = 0
    nn = 0
    sp = 1
    stack[0] = 0
    while sp > 0:
        sp -= 1
        node = stack[sp]
        d2 = point_node_dist2(com[node, 0], com[node, 1], com[node, 2], lo, hi, group, box0)
        soft = 2.0 * max(hmax[node], h_group)
        ok = node != group and _accept(node, d2, soft, theta, alpha, a_group, mn, bmax)
        if ok and clamped:
            ok = _box_gap2(lo, hi, node, group) > h_group * h_group
        if ok:
            if nf < far.shape[0]:
                far[nf] = node
            nf += 1
        elif left[node] < 0:
            if nn < near.shape[0]:
                near[nn] = node
            nn += 1
        else:
            stack[sp] = right[node]
            stack[sp + 1] = left[node]
            sp += 2
    return nf, nn


@nb.njit(cache=True, inline="always", fastmath=True)
def _multipole(dx, dy, dz, m, qxx, qxy, qxz, qyy, qyz, qzz):
    """Acceleration and potential (per unit G) at the offset (dx, dy, dz) from a node's
    centre of mass, of its mass m and traceless quadrupole Q (all zero: the monopole only):
    phi = -[m / r + r.Q.r / (2 r^5)], a = -m r / r^3 + Q.r / r^5 - 5/2 (r.Q.r) r / r^7."""
    r2 = dx * dx + dy * dy + dz * dz
    inv_r = 1.0 / math.sqrt(r2)
    inv_r2 = inv_r * inv_r
    inv_r3 = inv_r * inv_r2
    qx = qxx * dx + qxy * dy + qxz * dz
    qy = qxy * dx + qyy * dy + qyz * dz
    qz = qxz * dx + qyz * dy + qzz * dz
    rqr = dx * qx + dy * qy + dz * qz
    inv_r5 = inv_r3 * inv_r2
    c = 2.5 * rqr * inv_r5 * inv_r2
    return (qx * inv_r5 - (m * inv_r3 + c) * dx, qy * inv_r5 - (m * inv_r3 + c) * dy,
            qz * inv_r5 - (m * inv_r3 + c) * dz, -(m * inv_r + 0.5 * rqr * inv_r5))


@nb.njit(cache=True, inline="always")
def _node_multipole(x, y, z, node, mn, com, quad, quadrupole):
    """_multipole of node at (x, y, z), the same terms summed in another order: the
    per-particle refinement's copy. Every run's first force pass walks without pair lists
    (the lists' rows start too short), and under fastmath merging this into _multipole
    changed that pass's forces by 1.5e-15 (relative, measured 2026-12-16), which grew to
    1.2e-13 in the thesis run to t = 10 and 8e-13 in the star run to 10 t_dyn: the copy
    stays while runs must reproduce earlier versions to the bit.
    tests/unit/test_gravity.py checks that the two agree to round-off."""
    dx = x - com[node, 0]
    dy = y - com[node, 1]
    dz = z - com[node, 2]
    r2 = dx * dx + dy * dy + dz * dz
    inv_r = 1.0 / math.sqrt(r2)
    inv_r2 = inv_r * inv_r
    inv_r3 = inv_r * inv_r2
    m = mn[node]
    ax = -m * inv_r3 * dx
    ay = -m * inv_r3 * dy
    az = -m * inv_r3 * dz
    p = -m * inv_r
    if quadrupole:
        qx = quad[node, 0] * dx + quad[node, 1] * dy + quad[node, 2] * dz
        qy = quad[node, 1] * dx + quad[node, 3] * dy + quad[node, 4] * dz
        qz = quad[node, 2] * dx + quad[node, 4] * dy + quad[node, 5] * dz
        rqr = dx * qx + dy * qy + dz * qz
        inv_r5 = inv_r3 * inv_r2
        c = 2.5 * rqr * inv_r5 * inv_r2
        ax += qx * inv_r5 - c * dx
        ay += qy * inv_r5 - c * dy
        az += qz * inv_r5 - c * dz
        p -= 0.5 * rqr * inv_r5
    return ax, ay, az, p


@nb.njit(cache=True, inline="always")
def _copy_far(far, nf, mn, com, quad, fb, cx, cy, cz):
    """The group's far nodes into fb (10, .): centre of mass less (cx, cy, cz), mass and
    quadrupole, in fb's precision (the float64 walk passes the origin, the float32 walk the
    group's centre of mass)."""
    for q in range(nf):
        node = far[q]
        fb[0, q] = com[node, 0] - cx
        fb[1, q] = com[node, 1] - cy
        fb[2, q] = com[node, 2] - cz
        fb[3, q] = mn[node]
        for c in range(6):
            fb[4 + c, q] = quad[node, c]


@nb.njit(cache=True, inline="always")
def _gather_group(far, nf, near, nn, mn, com, quad, perm, start, end, pos, mass, h, fb, noff,
                  nbuf, nidx):
    """Copy the group's far nodes (centre of mass, mass, quadrupole) into fb (10, nf) and the
    particles of its near leaves (x, y, z, m, h and index) into nbuf (5, .), nidx, leaf q's
    slice being noff[q]:noff[q + 1], so every particle of the group then reads them in
    sequence (the buffers must be large enough)."""
    _copy_far(far, nf, mn, com, quad, fb, 0.0, 0.0, 0.0)
    o = 0
    for q in range(nn):
        node = near[q]
        noff[q] = o
        for kk in range(start[node], end[node]):
            j = perm[kk]
            nbuf[0, o] = pos[j, 0]
            nbuf[1, o] = pos[j, 1]
            nbuf[2, o] = pos[j, 2]
            nbuf[3, o] = mass[j]
            nbuf[4, o] = h[j]
            nidx[o] = j
            o += 1
    noff[nn] = o


@nb.njit(cache=True, inline="always")
def _group_lists(group, theta, alpha, a_ref, perm, start, end, left, right, lo, hi, mn, com,
                 hmax, bmax, far, near, stack, box0, clamped):
    """One group's interaction lists (_interaction_lists, with the group's smallest a_ref),
    the buffers grown as needed: (far, near, nf, nn, number of near particles)."""
    a_group = np.inf
    for k in range(start[group], end[group]):
        a_group = min(a_group, a_ref[perm[k]])
    nf, nn = _interaction_lists(group, theta, alpha, a_group, hmax[group], left, right, lo, hi,
                                mn, com, hmax, bmax, far, near, stack, box0, clamped)
    if nf > far.shape[0] or nn > near.shape[0]:
        far = np.empty(2 * max(nf, far.shape[0]), np.int64)
        near = np.empty(2 * max(nn, near.shape[0]), np.int64)
        nf, nn = _interaction_lists(group, theta, alpha, a_group, hmax[group], left, right, lo,
                                    hi, mn, com, hmax, bmax, far, near, stack, box0, clamped)
    n_near = 0
    for q in range(nn):
        n_near += end[near[q]] - start[near[q]]
    return far, near, nf, nn, n_near


# Once per group, not inlined into _walk: numba compiled the walk in 29 s inlined, 19 s not
# (2026-12-17), at the same speed (benchmarks/gravity_scaling.py --ns 30000: 540-550 ms
# inlined, 523-528 ms not). The per-particle helpers stay inlined: _near_softened as a call
# cost 5% of the walk.
@nb.njit(cache=True)
def _group(group, theta, alpha, a_ref, perm, start, end, left, right, lo, hi, mn, com, quad,
           hmax, bmax, pos, mass, h, far, near, stack, fb, noff, nbuf, nidx, box0):
    """One group's interaction lists, softened (_group_lists), and their contiguous copies
    (_gather_group), the buffers grown as needed. Returns the buffers (new ones where they
    grew), nf, nn and the number of near particles. box0 is the zero box (gravity is not
    periodic)."""
    far, near, nf, nn, n_near = _group_lists(group, theta, alpha, a_ref, perm, start, end, left,
                                             right, lo, hi, mn, com, hmax, bmax, far, near,
                                             stack, box0, False)
    if nf > fb.shape[1]:
        fb = np.empty((10, 2 * nf))
    if nn + 1 > noff.shape[0]:
        noff = np.empty(2 * nn + 1, np.int64)
    if n_near > nidx.shape[0]:
        nbuf = np.empty((5, 2 * n_near))
        nidx = np.empty(2 * n_near, np.int64)
    _gather_group(far, nf, near, nn, mn, com, quad, perm, start, end, pos, mass, h, fb, noff,
                  nbuf, nidx)
    return far, near, fb, noff, nbuf, nidx, nf, nn, n_near


@nb.njit(cache=True)
def _group32(group, theta, alpha, a_ref, perm, start, end, left, right, lo, hi, mn, com, quad,
             hmax, bmax, ts, far, near, stack, fb, nbuf, box0):
    """The pair-list walk's group (_group_lists with the clamp's box test): its far nodes
    (centre of mass, mass, quadrupole) into fb (10, .) and its near particles (x, y, z, m)
    into nbuf (4, .), both float32, positions as offsets from the group's centre of mass
    (taken in float64, so the offsets keep float32's relative precision however far the
    group is from the origin). ts (4, N): x, y, z, m in tree order (perm), so that each near
    leaf is one contiguous slice. Returns the buffers (new ones where they grew), nf,
    n_near."""
    far, near, nf, nn, n_near = _group_lists(group, theta, alpha, a_ref, perm, start, end, left,
                                             right, lo, hi, mn, com, hmax, bmax, far, near,
                                             stack, box0, True)
    if nf > fb.shape[1]:
        fb = np.empty((10, 2 * nf), np.float32)
    if n_near > nbuf.shape[1]:
        nbuf = np.empty((4, 2 * n_near), np.float32)
    cx, cy, cz = com[group, 0], com[group, 1], com[group, 2]
    _copy_far(far, nf, mn, com, quad, fb, cx, cy, cz)
    o = 0
    for q in range(nn):
        node = near[q]
        for kk in range(start[node], end[node]):
            nbuf[0, o] = ts[0, kk] - cx
            nbuf[1, o] = ts[1, kk] - cy
            nbuf[2, o] = ts[2, kk] - cz
            nbuf[3, o] = ts[3, kk]
            o += 1
    return far, near, fb, nbuf, nf, n_near


@nb.njit(cache=True, inline="always", fastmath=True)
def _far_sum(x, y, z, fb, nf):
    """Acceleration and potential at (x, y, z) of the group's accepted nodes (_multipole),
    on their contiguous copy fb (one vectorisable loop)."""
    ax = ay = az = 0.0
    p = 0.0
    for q in range(nf):
        fx, fy, fz, fp = _multipole(x - fb[0, q], y - fb[1, q], z - fb[2, q], fb[3, q],
                                    fb[4, q], fb[5, q], fb[6, q], fb[7, q], fb[8, q], fb[9, q])
        ax += fx
        ay += fy
        az += fz
        p += fp
    return ax, ay, az, p


# float32 constants: a float64 literal would promote the float32 sums to float64
_ZERO32 = np.float32(0.0)
_ONE32 = np.float32(1.0)
_HALF32 = np.float32(0.5)
_FIVE_HALVES32 = np.float32(2.5)


@nb.njit(cache=True, inline="always", fastmath=True, error_model="numpy")
def _far_sum32(x, y, z, fb, nf):
    """_far_sum in float32: the acceleration and potential at the offset (x, y, z) (from
    the group's centre of mass, float32) of the group's accepted nodes in fb (float32,
    _group32), _multipole's formulas. Eight lanes to a vector instead of four, and a
    single-precision sqrt and divide: 2.5x the double loop's rate on this host's AVX2."""
    ax = ay = az = p = _ZERO32
    for q in range(nf):
        dx = x - fb[0, q]
        dy = y - fb[1, q]
        dz = z - fb[2, q]
        r2 = dx * dx + dy * dy + dz * dz
        inv_r = _ONE32 / math.sqrt(r2)
        inv_r2 = inv_r * inv_r
        inv_r3 = inv_r * inv_r2
        qx = fb[4, q] * dx + fb[5, q] * dy + fb[6, q] * dz
        qy = fb[5, q] * dx + fb[7, q] * dy + fb[8, q] * dz
        qz = fb[6, q] * dx + fb[8, q] * dy + fb[9, q] * dz
        rqr = dx * qx + dy * qy + dz * qz
        inv_r5 = inv_r3 * inv_r2
        c = fb[3, q] * inv_r3 + _FIVE_HALVES32 * rqr * inv_r5 * inv_r2
        ax += qx * inv_r5 - c * dx
        ay += qy * inv_r5 - c * dy
        az += qz * inv_r5 - c * dz
        p -= fb[3, q] * inv_r + _HALF32 * rqr * inv_r5
    return ax, ay, az, p


@nb.njit(cache=True, inline="always", fastmath=True, error_model="numpy")
def _near_point_masses32(x, y, z, h_i, nbuf, n_near):
    """Acceleration and potential at the offset (x, y, z) of a particle of smoothing length
    h_i from the group's near particles (nbuf, float32, _group32): point masses, each
    separation clamped from below at the particle's own h_i, i.e. -m r / max(r, h_i)^3 and
    -m / max(r, h_i). _soft_pairs subtracts the same clamped terms inside the kernels, so
    the clamp only bounds what float32 is asked to cancel: the Newtonian term of a close
    pair (r << h) is large and the softened one that replaces it is not, and float32's
    6e-8 of it would otherwise land in the force (2.9e-4 of |a| in
    tests/unit/test_gravity.py's star, whose closest pairs are ~1e-3 h apart). The clamp
    is the particle's own h (a scalar in this loop, not max(h_i, h_j), which would be one
    more stream to load). The particle itself (r = 0) adds nothing. One branch-free,
    vectorisable loop."""
    ax = ay = az = p = _ZERO32
    a2 = h_i * h_i
    for o in range(n_near):
        dx = x - nbuf[0, o]
        dy = y - nbuf[1, o]
        dz = z - nbuf[2, o]
        r2 = dx * dx + dy * dy + dz * dz
        inv_r = _ONE32 / math.sqrt(max(r2, a2)) if r2 > _ZERO32 else _ZERO32
        mr = nbuf[3, o] * inv_r
        f = mr * inv_r * inv_r
        ax -= f * dx
        ay -= f * dy
        az -= f * dz
        p -= mr
    return ax, ay, az, p


@nb.njit(cache=True, inline="always", fastmath=True)
def _near_softened(i, x, y, z, group, near, nn, noff, nbuf, nidx, h, kid, theta, alpha, a_ref,
                   mn, com, quad, quadrupole, hmax, bmax):
    """Acceleration and potential at particle i of the group's near leaves, each leaf first
    tried as a multipole from i's own position (Barnes 1990's per-particle refinement), the
    rest pair by pair with the kernel softening."""
    ax = ay = az = 0.0
    p = 0.0
    hi_ = h[i]
    for q in range(nn):
        node = near[q]
        # a leaf too close for the whole group may still pass from this particle
        dx = x - com[node, 0]
        dy = y - com[node, 1]
        dz = z - com[node, 2]
        d2 = dx * dx + dy * dy + dz * dz
        soft = 2.0 * max(hi_, hmax[node])
        # (a leaf holding i never passes from i's position: b_max >= d there)
        if node != group and _accept(node, d2, soft, theta, alpha, a_ref[i], mn, bmax):
            fx, fy, fz, fp = _node_multipole(x, y, z, node, mn, com, quad, quadrupole)
            ax += fx
            ay += fy
            az += fz
            p += fp
            continue
        for o in range(noff[q], noff[q + 1]):
            if nidx[o] == i:
                continue
            dx = x - nbuf[0, o]
            dy = y - nbuf[1, o]
            dz = z - nbuf[2, o]
            r2 = dx * dx + dy * dy + dz * dz
            h_j = nbuf[4, o]
            s2 = 2.0 * max(hi_, h_j)
            if r2 >= s2 * s2:  # both kernels: plain Newtonian
                inv_r = 1.0 / math.sqrt(r2)
                f = nbuf[3, o] * inv_r * inv_r * inv_r
                pp = nbuf[3, o] * inv_r
            else:
                r = math.sqrt(r2)
                f = nbuf[3, o] * pair_force_factor(r, hi_, h_j, kid)
                pp = nbuf[3, o] * pair_potential_factor(r, hi_, h_j, kid)
            ax -= f * dx
            ay -= f * dy
            az -= f * dz
            p -= pp
    return ax, ay, az, p


# fastmath: lets LLVM vectorise the sums over the group's contiguous buffers (1.8x on one
# thread at N = 2e4, results within 4e-15 of the strict-IEEE walk); each particle's sums
# still run in a fixed order on one thread, so they do not depend on the thread count.
@nb.njit(cache=True, parallel=True, fastmath=True)
def _walk(pos, mass, h, kid, theta, alpha, a_ref, quadrupole, groups, perm, start, end, left,
          right, lo, hi, mn, com, quad, hmax, bmax, acc, pot):
    """The walk without pair lists, in float64: each group's far nodes as multipoles, its
    near leaves softened pair by pair, with the per-particle refinement (_near_softened).
    quad is zero for a monopole walk."""
    nl = groups.shape[0]
    n_chunks = (nl + CHUNK_LEAVES - 1) // CHUNK_LEAVES
    for ch in nb.prange(n_chunks):
        far = np.empty(512, np.int64)
        near = np.empty(256, np.int64)
        stack = np.empty(128, np.int64)
        fb = np.empty((10, 512))
        noff = np.empty(257, np.int64)
        nbuf = np.empty((5, 4096))
        nidx = np.empty(4096, np.int64)
        box0 = np.zeros(3)
        for li in range(ch * CHUNK_LEAVES, min(nl, (ch + 1) * CHUNK_LEAVES)):
            group = groups[li]
            far, near, fb, noff, nbuf, nidx, nf, nn, n_near = _group(
                group, theta, alpha, a_ref, perm, start, end, left, right, lo, hi, mn, com,
                quad, hmax, bmax, pos, mass, h, far, near, stack, fb, noff, nbuf, nidx, box0)
            for k in range(start[group], end[group]):
                i = perm[k]
                x, y, z = pos[i, 0], pos[i, 1], pos[i, 2]
                ax, ay, az, p = _far_sum(x, y, z, fb, nf)
                fx, fy, fz, fp = _near_softened(i, x, y, z, group, near, nn, noff, nbuf, nidx,
                                                h, kid, theta, alpha, a_ref, mn, com, quad,
                                                quadrupole, hmax, bmax)
                acc[i, 0] = ax + fx
                acc[i, 1] = ay + fy
                acc[i, 2] = az + fz
                pot[i] = p + fp


# float32 sums (see tree_gravity): each particle's sums run in a fixed order on one thread,
# so the results do not depend on the thread count. error_model "numpy": a division that
# numba must check for zero (Python's ZeroDivisionError) is an early exit from the loop,
# and LLVM does not vectorise a loop with one (the near loop ran 4.8 ns an interaction
# instead of 1.0, one thread, 2026-12-18).
@nb.njit(cache=True, parallel=True, fastmath=True, error_model="numpy")
def _walk_lists(pos, mass, h, theta, alpha, a_ref, groups, perm, start, end, left, right, lo, hi,
                mn, com, quad, hmax, bmax, acc, pot):
    """The walk with the SPH pair lists: each group's far nodes as multipoles and its near
    leaves as Newtonian point masses, in float32 about the group's centre of mass
    (_group32); the softening of every pair within a kernel then comes from _soft_pairs,
    whether the walk summed the pair directly or within a multipole."""
    n = perm.shape[0]
    ts = np.empty((4, n))  # positions and masses in tree order: the near leaves' copies
    for k in nb.prange(n):  # are then contiguous reads, not gathers through perm
        p = perm[k]
        ts[0, k] = pos[p, 0]
        ts[1, k] = pos[p, 1]
        ts[2, k] = pos[p, 2]
        ts[3, k] = mass[p]
    nl = groups.shape[0]
    n_chunks = (nl + CHUNK_LEAVES - 1) // CHUNK_LEAVES
    for ch in nb.prange(n_chunks):
        far = np.empty(512, np.int64)
        near = np.empty(256, np.int64)
        stack = np.empty(128, np.int64)
        fb = np.empty((10, 512), np.float32)
        nbuf = np.empty((4, 4096), np.float32)
        box0 = np.zeros(3)
        for li in range(ch * CHUNK_LEAVES, min(nl, (ch + 1) * CHUNK_LEAVES)):
            group = groups[li]
            far, near, fb, nbuf, nf, n_near = _group32(
                group, theta, alpha, a_ref, perm, start, end, left, right, lo, hi, mn, com,
                quad, hmax, bmax, ts, far, near, stack, fb, nbuf, box0)
            cx, cy, cz = com[group, 0], com[group, 1], com[group, 2]
            for k in range(start[group], end[group]):
                i = perm[k]
                x = np.float32(pos[i, 0] - cx)
                y = np.float32(pos[i, 1] - cy)
                z = np.float32(pos[i, 2] - cz)
                ax, ay, az, p = _far_sum32(x, y, z, fb, nf)
                fx, fy, fz, fp = _near_point_masses32(x, y, z, np.float32(h[i]), nbuf, n_near)
                acc[i, 0] = np.float64(ax) + np.float64(fx)
                acc[i, 1] = np.float64(ay) + np.float64(fy)
                acc[i, 2] = np.float64(az) + np.float64(fz)
                pot[i] = np.float64(p) + np.float64(fp)


@nb.njit(cache=True, parallel=True, fastmath=True, error_model="numpy")
def _soft_pairs(rows, count, pos, mass, h, kid, acc_p, pot_p):
    """The softening of every pair inside a kernel, r_ij < 2 max(h_i, h_j), once, both
    sides: the mean kernel-softened force and potential (hybrid.kernels.softened_factors)
    minus what _walk_lists gave each side, the Newtonian ones with r clamped at that side's
    own h (_near_point_masses32). The pairs are those of the SPH force pass (the density
    pass's gather lists, rows[i, :count[i]]: j != i with r_ij < 2 h_i; a pair in both rows
    is taken by the lower index, hybrid.sph.forces._forces_lists). Work item t takes the
    particles item_range(t, N, T) into acc_p[t], pot_p[t] (zeroed here; hybrid.parallel).

    Each row in three loops: its partners' offsets, h and m staged contiguously (the
    gathers), the factors of both sides in one branch-free loop that LLVM vectorises
    (a pair the other row takes weighted by 0), then the partners' sides scattered. One
    row's sums run in a fixed order, so the results do not depend on the thread count."""
    n = h.shape[0]
    n_items = acc_p.shape[0]
    width = rows.shape[1]
    inv_h = np.empty(n)  # once per particle, not once per pair
    for i in nb.prange(n):
        inv_h[i] = 1.0 / h[i]
    for t in nb.prange(n_items):
        acc, pot = acc_p[t], pot_p[t]
        acc[:, :] = 0.0
        pot[:] = 0.0
        st = np.empty((7, width))  # dx, dy, dz, h_j, 1 / h_j, m_j, 1 if j < i
        side = np.empty((2, width))  # j's force and potential factor, times m_i
        lo_i, hi_i = item_range(t, n, n_items)
        for i in range(lo_i, hi_i):
            xi, yi, zi = pos[i, 0], pos[i, 1], pos[i, 2]
            h_i, inv_hi = h[i], inv_h[i]
            m_i = mass[i]
            c = count[i]
            for q in range(c):
                j = rows[i, q]
                st[0, q] = xi - pos[j, 0]
                st[1, q] = yi - pos[j, 1]
                st[2, q] = zi - pos[j, 2]
                st[3, q] = h[j]
                st[4, q] = inv_h[j]
                st[5, q] = mass[j]
                st[6, q] = 1.0 if j < i else 0.0
            ax = ay = az = 0.0
            p = 0.0
            for q in range(c):
                dx, dy, dz, h_j, inv_hj = st[0, q], st[1, q], st[2, q], st[3, q], st[4, q]
                r2 = dx * dx + dy * dy + dz * dz
                inv_r = 1.0 / math.sqrt(r2)  # the pair's one division (inf at r = 0)
                r = r2 * inv_r if r2 > 0.0 else 0.0
                # a pair also in j's row (r < 2 h_j) with j < i: j takes it
                take = 0.0 if st[6, q] > 0.0 and r < 2.0 * h_j else 1.0
                fi, pi_ = softened_factors(r, inv_r, h_i, inv_hi, kid)
                fj, pj = softened_factors(r, inv_r, h_j, inv_hj, kid)
                f_s = 0.5 * (fi + fj)
                p_s = 0.5 * (pi_ + pj)
                # the walk summed the pair as Newtonian with r clamped at the target's own
                # h (_near_point_masses32): h_i on i's side, h_j on j's
                inv_ri = min(inv_r, inv_hi)
                inv_rj = min(inv_r, inv_hj)
                wi = take * st[5, q]
                dfi = wi * (f_s - inv_ri * inv_ri * inv_ri)
                ax -= dfi * dx
                ay -= dfi * dy
                az -= dfi * dz
                p -= wi * (p_s - inv_ri)
                side[0, q] = take * m_i * (f_s - inv_rj * inv_rj * inv_rj)
                side[1, q] = take * m_i * (p_s - inv_rj)
            for q in range(c):
                j = rows[i, q]
                acc[j, 0] += side[0, q] * st[0, q]
                acc[j, 1] += side[0, q] * st[1, q]
                acc[j, 2] += side[0, q] * st[2, q]
                pot[j] -= side[1, q]
            acc[i, 0] += ax
            acc[i, 1] += ay
            acc[i, 2] += az
            pot[i] += p


def tree_gravity(tree, pos, mass, h, kid: int, theta: float = 0.5, quadrupole: bool = True,
                 G: float = 1.0, alpha: float = 0.0, a_ref=None, pairs=None):
    """Softened self-gravity on ``tree`` (built on pos): accelerations (N, 3) and potentials
    (N,), with E_pot = 1/2 sum m_i phi_i.

    Opening criterion: geometric with angle ``theta``, and with alpha > 0 and ``a_ref``
    (N,) (each particle's |a| from a recent pass, > 0, in G = 1 units) also the relative
    criterion with tolerance alpha (module docstring); a_ref = 0 opens every node for that
    particle's group.

    ``pairs`` = (rows, count), the SPH density pass's gather lists at these positions and h
    (hybrid.sph.density.compute_density; every row complete): the walk's sums then run in
    float32, the near field as clamped Newtonian point masses in one vectorised loop
    (_near_point_masses32), and the softening is added pair by pair over the lists, which
    hold every pair closer than 2 max(h_i, h_j) (_soft_pairs; Phantom adds the short-range
    softening in its SPH neighbour loop the same way); module docstring. Otherwise (float64)
    each near pair tests the softening itself. Thesis star, N = 2e4, cubic
    spline with 40 neighbours, theta 0.5, two threads: 52.6 against 69.2 ms, median force
    error 3.5e-4 against 5.7e-4 (docs/log/2026-12-14-performance.md)."""
    pos = np.ascontiguousarray(pos, np.float64)
    mass = np.ascontiguousarray(mass, np.float64)
    h = np.ascontiguousarray(h, np.float64)
    mn, com, quad, hmax, bmax = node_moments(pos, mass, h, tree.perm, tree.start, tree.end,
                                             tree.left, tree.right, tree.lo, tree.hi)
    if not quadrupole:
        quad[:] = 0.0  # the monopole walk: the multipoles' quadrupole terms vanish
    n = pos.shape[0]
    if alpha > 0.0:
        # a_ref = 0 at a particle accepts no node for its group (its sums are then direct)
        if a_ref is None or not np.all(np.asarray(a_ref) >= 0.0):
            raise ValueError("the relative opening criterion needs a finite a_ref >= 0 at "
                             "every particle")
        a_ref = np.ascontiguousarray(a_ref, np.float64) / G  # the walk works in G = 1
    else:
        alpha, a_ref = 0.0, np.zeros(n)  # read, not used
    acc, pot = np.zeros((n, 3)), np.zeros(n)
    if pairs is not None:
        rows, count = pairs
        if count.shape[0] != n or (n and int(count.max()) > rows.shape[1]):
            raise ValueError("tree_gravity: pair lists incomplete (rows too short)")
        _walk_lists(pos, mass, h, float(theta), float(alpha), a_ref, tree.groups, tree.perm,
                    tree.start, tree.end, tree.left, tree.right, tree.lo, tree.hi, mn, com,
                    quad, hmax, bmax, acc, pot)
        acc_p, pot_p = np.empty((PASS_ITEMS, n, 3)), np.empty((PASS_ITEMS, n))
        _soft_pairs(rows, count, pos, mass, h, int(kid), acc_p, pot_p)
        add_items(acc_p, acc)
        add_items(pot_p, pot)
        if G != 1.0:
            acc *= G
            pot *= G
        return acc, pot
    _walk(pos, mass, h, int(kid), float(theta), float(alpha), a_ref, bool(quadrupole),
          tree.groups, tree.perm, tree.start, tree.end, tree.left, tree.right, tree.lo,
          tree.hi, mn, com, quad, hmax, bmax, acc, pot)
    if G != 1.0:
        acc *= G
        pot *= G
    return acc, pot

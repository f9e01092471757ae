"""k-d tree over particle positions (numba free functions, cache=True, no jitclass).

Built by recursive median splits along the longest extent of each node's particle bounding box
(Bentley 1975; as in Gadget-4's and pytreegrav's trees, which use octrees), so leaves hold
between LEAF/2 and LEAF particles wherever the particles are: the depth adapts to clustering
(a star whose h varies by 100x costs no more per particle than a uniform box). One tree serves
the SPH neighbour search (with per-node maximum h for symmetric searches) and, through its
node moments, the Barnes-Hut gravity.

Nodes are numbered in creation order, a parent before its children, so bottom-up passes run
over node indices in reverse.

Arrays (M nodes): start, end (M,) int64 index ranges into ``perm``; left, right (M,) int64
children (-1 at leaves); lo, hi (M, 3) float64 particle bounding boxes.
"""
from __future__ import annotations

from typing import NamedTuple

import numba as nb
import numpy as np

__all__ = ["Tree", "build_tree", "refit_tree", "node_hmax", "LEAF"]

LEAF = 12
# Largest group of the gravity walk (one interaction list per group; Barnes 1990). Nodes of
# up to 2 LEAF particles (~20 on average) instead of the leaves (~10): thesis polytrope,
# N = 2e4, cubic spline 40, theta 0.5, 2 threads, interleaved: walk + pair softening 53.3 ->
# 47.6 ms (48 particles: 53.2, 96: 68.6 ms), median force error 3.5e-4 -> 2.9e-4 (a larger
# group box opens more nodes), 99th percentile 2.4e-3 -> 1.9e-3
# (docs/log/2026-12-14-performance.md). With the walk's float32 sums (2026-12-18) groups of
# 4 LEAF were 9% faster still and more accurate in force, but the thesis encounter's energy
# error at Courant 0.1 (N = 1000, t = 0..8) rose from 1.9e-6 to 3.4e-6 (6.4e-6 together
# with nodes accepted inside the kernel radii): docs/log/2026-12-18-float32-walk.md.
GROUP = 2 * LEAF


class Tree(NamedTuple):
    perm: np.ndarray
    start: np.ndarray
    end: np.ndarray
    left: np.ndarray
    right: np.ndarray
    lo: np.ndarray
    hi: np.ndarray
    n_nodes: int
    leaves: np.ndarray  # leaf node indices in tree (spatial) order, found once at build
    groups: np.ndarray  # the walk groups of the gravity (hybrid.gravity.tree): the largest
    #                     nodes of <= GROUP particles, in tree order, found once at build


@nb.njit(cache=True)
def _select(perm, keys, lo, hi, k):
    """Reorder perm[lo:hi] so that keys[perm[k]] is the k-th smallest (Hoare quickselect)."""
    while hi - lo > 1:
        # median of three pivot keeps clustered/sorted inputs at O(n)
        mid = (lo + hi - 1) // 2
        a, b, c = keys[perm[lo]], keys[perm[mid]], keys[perm[hi - 1]]
        if (a <= b <= c) or (c <= b <= a):
            pivot = b
        elif (b <= a <= c) or (c <= a <= b):
            pivot = a
        else:
            pivot = c
        i, j = lo, hi - 1
        while i <= j:
            while keys[perm[i]] < pivot:
                i += 1
            while keys[perm[j]] > pivot:
                j -= 1
            if i <= j:
                tmp = perm[i]
                perm[i] = perm[j]
                perm[j] = tmp
                i += 1
                j -= 1
        if k <= j:
            hi = j + 1
        elif k >= i:
            lo = i
        else:
            return


@nb.njit(cache=True, inline="always")
def _fit_box(pos, perm, s, e, lo, hi, node):
    """lo[node], hi[node] = the bounding box of particles perm[s:e]."""
    for d in range(3):
        lo[node, d] = np.inf
        hi[node, d] = -np.inf
    for k in range(s, e):
        p = perm[k]
        for d in range(3):
            x = pos[p, d]
            if x < lo[node, d]:
                lo[node, d] = x
            if x > hi[node, d]:
                hi[node, d] = x


@nb.njit(cache=True)
def _build(pos, leaf):
    n = pos.shape[0]
    max_nodes = 4 * (n // max(leaf // 2, 1) + 1) + 4
    perm = np.arange(n)
    start = np.empty(max_nodes, np.int64)
    end = np.empty(max_nodes, np.int64)
    left = np.full(max_nodes, -1, np.int64)
    right = np.full(max_nodes, -1, np.int64)
    lo = np.empty((max_nodes, 3))
    hi = np.empty((max_nodes, 3))
    keys = np.empty(n)
    stack = np.empty(256, np.int64)
    start[0], end[0] = 0, n
    n_nodes = 1
    sp = 0
    stack[sp] = 0
    sp += 1
    while sp > 0:
        sp -= 1
        node = stack[sp]
        s, e = start[node], end[node]
        _fit_box(pos, perm, s, e, lo, hi, node)
        if e - s <= leaf:
            continue
        axis = 0
        ext = hi[node, 0] - lo[node, 0]
        for d in range(1, 3):
            if hi[node, d] - lo[node, d] > ext:
                ext = hi[node, d] - lo[node, d]
                axis = d
        if ext == 0.0:
            continue  # coincident particles: keep them in one leaf
        for k in range(s, e):
            keys[perm[k]] = pos[perm[k], axis]
        m = (s + e) // 2
        _select(perm, keys, s, e, m)
        c0, c1 = n_nodes, n_nodes + 1
        n_nodes += 2
        start[c0], end[c0] = s, m
        start[c1], end[c1] = m, e
        left[node], right[node] = c0, c1
        stack[sp] = c1
        stack[sp + 1] = c0
        sp += 2
    return perm, start, end, left, right, lo, hi, n_nodes


def build_tree(pos: np.ndarray, leaf: int = LEAF) -> Tree:
    """Build the k-d tree of positions (N, 3) float64."""
    pos = np.ascontiguousarray(pos, dtype=np.float64)
    perm, start, end, left, right, lo, hi, m = _build(pos, leaf)
    left = left[:m]
    leaves = np.ascontiguousarray(np.nonzero(left < 0)[0], dtype=np.int64)
    start, end, right = start[:m], end[:m], right[:m]
    return Tree(perm, start, end, left, right, lo[:m], hi[:m], int(m), leaves,
                _groups(start, end, left, right, GROUP))


@nb.njit(cache=True)
def _groups(start, end, left, right, size):
    """The largest nodes holding at most ``size`` particles (each particle in exactly one),
    in tree order (by their first particle)."""
    out = np.empty(start.shape[0], np.int64)
    n = 0
    stack = np.empty(256, np.int64)
    sp = 1
    stack[0] = 0
    while sp > 0:
        sp -= 1
        node = stack[sp]
        if end[node] - start[node] <= size or left[node] < 0:
            out[n] = node
            n += 1
            continue
        stack[sp] = right[node]
        stack[sp + 1] = left[node]
        sp += 2
    return out[:n]


@nb.njit(cache=True)
def _refit(pos, perm, start, end, left, right, lo, hi):
    for node in range(start.shape[0] - 1, -1, -1):
        if left[node] < 0:
            _fit_box(pos, perm, start[node], end[node], lo, hi, node)
        else:
            a, b = left[node], right[node]
            for d in range(3):
                lo[node, d] = min(lo[a, d], lo[b, d])
                hi[node, d] = max(hi[a, d], hi[b, d])


def refit_tree(tree: Tree, pos: np.ndarray) -> Tree:
    """The same tree with its boxes refitted (in place) to the particles' new positions.

    The particle grouping stays that of the build, so after moves the boxes may overlap
    more, but they bound their particles exactly: every neighbour search on the refitted
    tree is exact, at O(N) cost instead of a rebuild (the Bridge's coupling substeps move
    the gas a little between SPH steps)."""
    _refit(np.ascontiguousarray(pos, np.float64), tree.perm, tree.start, tree.end, tree.left,
           tree.right, tree.lo, tree.hi)
    return tree


@nb.njit(cache=True)
def node_hmax(perm, start, end, left, right, h):
    """Largest h in each node, (M,), bottom-up (children are numbered after parents)."""
    m = start.shape[0]
    out = np.zeros(m)
    for node in range(m - 1, -1, -1):
        if left[node] < 0:
            v = 0.0
            for k in range(start[node], end[node]):
                if h[perm[k]] > v:
                    v = h[perm[k]]
            out[node] = v
        else:
            out[node] = max(out[left[node]], out[right[node]])
    return out

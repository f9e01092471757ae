"""Tree neighbour search against brute force, open and periodic, on clustered particles."""
import numpy as np
import pytest

from hybrid.tree import neighbour_lists
from hybrid.tree import build_tree


def _brute(pos, radius, box, symmetric):
    d = pos[None, :, :] - pos[:, None, :]
    for k in range(3):
        if box[k] > 0:
            d[..., k] -= box[k] * np.round(d[..., k] / box[k])
    r = np.sqrt((d**2).sum(-1))
    reach = np.maximum(radius[:, None], radius[None, :]) if symmetric else radius[:, None]
    return [set(np.nonzero(r[i] < reach[i])[0]) for i in range(len(pos))]


def _star_like(n, rng):
    # density ~ r^-2.5 inside a unit sphere: h varies by ~100x from centre to surface
    r = rng.random(n) ** 4
    v = rng.normal(size=(n, 3))
    return r[:, None] * v / np.linalg.norm(v, axis=1)[:, None]


@pytest.mark.parametrize("symmetric", [False, True])
@pytest.mark.parametrize("periodic", [False, True])
def test_matches_brute_force(symmetric, periodic):
    rng = np.random.default_rng(4)
    n = 1500
    if periodic:
        box = np.array([1.0, 0.5, 0.5])
        pos = rng.random((n, 3)) * box
    else:
        box = np.zeros(3)
        pos = _star_like(n, rng)
    radius = 0.02 + 0.2 * rng.random(n) * (0.3 if periodic else 1.0)
    tree = build_tree(pos)
    off, flat = neighbour_lists(tree, pos, radius, box, symmetric)
    ref = _brute(pos, radius, box, symmetric)
    for i in range(n):
        got = flat[off[i]:off[i + 1]]
        assert len(got) == len(set(got))
        assert set(got) == ref[i]


def test_tree_leaves_partition_particles():
    rng = np.random.default_rng(0)
    pos = _star_like(5000, rng)
    t = build_tree(pos)
    leaves = np.nonzero(t.left < 0)[0]
    assert np.array_equal(np.sort(t.perm), np.arange(5000))
    assert (t.end[leaves] - t.start[leaves]).sum() == 5000
    for node in leaves[:200]:
        p = pos[t.perm[t.start[node]:t.end[node]]]
        assert np.all(p >= t.lo[node] - 1e-15) and np.all(p <= t.hi[node] + 1e-15)


def test_gravity_groups_partition_particles():
    # the walk groups: the largest nodes of <= GROUP particles, every particle in one
    from hybrid.tree import GROUP

    rng = np.random.default_rng(0)
    t = build_tree(_star_like(5000, rng))
    g = t.groups
    size = t.end[g] - t.start[g]
    assert size.sum() == 5000 and np.all(size <= GROUP)
    assert np.array_equal(np.sort(t.start[g]), t.start[g])  # in tree order
    cover = np.zeros(5000, int)
    for node in g:
        cover[t.start[node]:t.end[node]] += 1
    assert np.all(cover == 1)
    # largest: a group's parent holds more than GROUP
    parent = {int(c): p for p in np.flatnonzero(t.left >= 0) for c in (t.left[p], t.right[p])}
    assert all(t.end[parent[n]] - t.start[parent[n]] > GROUP for n in g if n in parent)
    assert 1.5 < 5000 / len(g) / (5000 / len(t.leaves)) < 2.5  # about twice a leaf


def test_refitted_tree_finds_the_same_neighbours():
    from hybrid.tree import refit_tree

    rng = np.random.default_rng(4)
    pos = rng.normal(size=(800, 3))
    tree = build_tree(pos)
    moved = pos + 0.05 * rng.normal(size=pos.shape)
    radius = np.full(800, 0.3)
    refit_tree(tree, moved)
    off, flat = neighbour_lists(tree, moved, radius)
    off2, flat2 = neighbour_lists(build_tree(moved), moved, radius)
    for i in range(800):
        assert set(flat[off[i]:off[i + 1]]) == set(flat2[off2[i]:off2[i + 1]])
    # the refitted boxes bound their particles exactly
    for node in range(tree.n_nodes):
        p = moved[tree.perm[tree.start[node]:tree.end[node]]]
        assert np.array_equal(p.min(axis=0), tree.lo[node])
        assert np.array_equal(p.max(axis=0), tree.hi[node])

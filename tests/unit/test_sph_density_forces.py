"""SPH density (h-rho, grad-h, limited h) and forces (conservation, pressure gradient)."""
import math
from types import SimpleNamespace

import numpy as np
import pytest

from hybrid.initial import _lattice
from hybrid.sph.density import compute_density, h_from_density
from hybrid.sph.hydro import Hydro
from hybrid.scene import SPHParams
from hybrid.state import GasState
from hybrid.units import get_units

KID = 0
N_NGB = 128


def _box(n=16, ny=8):
    dx = 1.0 / n
    pos = _lattice(n, ny, ny, dx, (-0.5, -ny * dx / 2, -ny * dx / 2))
    return pos, dx, np.array([1.0, ny * dx, ny * dx])


def test_uniform_lattice_density_and_h_rho_relation():
    pos, dx, box = _box()
    mass = np.full(len(pos), dx**3)
    h = np.full(len(pos), 1.0 * dx)
    rho, omega, *_ = compute_density(pos, mass, h, kid=KID, n_ngb=N_NGB, box=box)
    assert np.allclose(rho, 1.0, rtol=5e-3), "density of a unit-density lattice"
    # every h solves (4/3) pi (2h)^3 rho = N_ngb m
    assert np.allclose(h, h_from_density(mass, rho, N_NGB), rtol=1e-8)
    assert np.all((omega > 0.8) & (omega < 1.2))


def test_limited_h_clamps_to_floor_and_ceiling():
    pos, dx, box = _box()
    mass = np.full(len(pos), dx**3)
    h_free = np.full(len(pos), dx)
    compute_density(pos, mass, h_free, kid=KID, n_ngb=N_NGB, box=box)
    for lim in (dict(hfloor=1.2 * h_free.max()), dict(hceiling=0.8 * h_free.min())):
        h = np.full(len(pos), dx)
        rho, omega, *_ = compute_density(pos, mass, h, kid=KID, n_ngb=N_NGB, box=box, **lim)
        expected = lim.get("hfloor", lim.get("hceiling"))
        assert np.allclose(h, expected, rtol=1e-12)
        assert np.all(omega == 1.0), "a clamped h does not follow rho: Omega = 1"


@pytest.mark.parametrize("start", [1.0 + 3e-5, 1.0 - 2e-4, 0.5, 2.0])
def test_h_solution_meets_the_tolerance_from_near_and_far_starts(start):
    # starts near the root end with a Newton step taken without a confirming sum (the pass
    # sums rho and Omega at the new h afterwards); far ones iterate: both land within the
    # tolerance of the root, with rho and Omega the sums at the returned h
    gas = _random_gas(n=800)
    h_ref = gas.h.copy()
    rho0, omega0, *_ = compute_density(gas.pos, gas.mass, h_ref, kid=KID, n_ngb=N_NGB,
                                       tol=1e-12)
    h = h_ref * start
    rho, omega, *_ = compute_density(gas.pos, gas.mass, h, kid=KID, n_ngb=N_NGB)
    # within the tolerance (1e-6) of the root found at 1e-12
    assert np.max(np.abs(h / h_ref - 1.0)) < 1e-6
    # the sums belong to the returned h: re-summing there (h held, tol reached at once)
    # gives the same values
    h2 = h.copy()
    rho2, omega2, *_ = compute_density(gas.pos, gas.mass, h2, kid=KID, n_ngb=N_NGB, tol=1e-3)
    assert np.array_equal(h2, h)
    np.testing.assert_allclose(rho, rho2, rtol=1e-13)
    np.testing.assert_allclose(omega, omega2, rtol=1e-12)


def _random_gas(seed=3, n=600):
    rng = np.random.default_rng(seed)
    pos = rng.normal(size=(n, 3)) * np.array([1.0, 0.6, 0.4])
    vel = rng.normal(size=(n, 3)) * 0.3
    mass = rng.uniform(0.5, 1.5, n) / n
    u = rng.uniform(0.5, 2.0, n)
    return GasState(pos=pos, vel=vel, mass=mass, u=u, h=np.full(n, 0.3))


@pytest.mark.parametrize("viscosity", ["standard", "signal"])
def test_momentum_and_energy_are_conserved_pairwise(viscosity):
    gas = _random_gas()
    hy = Hydro(SPHParams(viscosity=viscosity, n_neighbours=64), None, get_units("iau"))
    hy.compute(gas)
    force = gas.mass[:, None] * gas.acc
    scale = np.abs(force).sum(axis=0)
    assert np.all(np.abs(force.sum(axis=0)) < 1e-13 * scale), "total force"
    # dE/dt = sum m (v . a + du/dt) = 0 exactly for the SPH equations (with viscosity)
    de = np.sum(gas.mass * (np.einsum("ij,ij->i", gas.vel, gas.acc) + gas.du))
    de_scale = np.sum(gas.mass * (np.abs(np.einsum("ij,ij->i", gas.vel, gas.acc))
                                  + np.abs(gas.du)))
    assert abs(de) < 1e-12 * de_scale, "energy rate"
    assert np.sum(gas.mass * gas.du) > -de_scale  # sanity: finite


def test_pressure_gradient_acceleration():
    pos, dx, box = _box(32, 8)
    eps = 0.1
    u = 1.5 * (1 + eps * np.sin(2 * np.pi * pos[:, 0]))
    gas = GasState(pos=pos, vel=np.zeros_like(pos), mass=dx**3, u=u, h=1.2 * dx)
    Hydro(None, None, get_units("iau"), box=box).compute(gas)
    exact = -(2 / 3) * 1.5 * eps * 2 * np.pi * np.cos(2 * np.pi * pos[:, 0])
    slope = np.polyfit(exact, gas.acc[:, 0], 1)[0]
    assert slope == pytest.approx(1.0, abs=0.02), "a = -grad P / rho"
    assert np.max(np.abs(gas.acc[:, 1:])) < 1e-10


def _members(gas, n_members=40, seed=5):
    # a compact group (the particles nearest a point), as near a point mass
    r = np.linalg.norm(gas.pos - gas.pos[np.random.default_rng(seed).integers(gas.n)], axis=1)
    return np.sort(np.argsort(r)[:n_members])


@pytest.mark.parametrize("self_gravity", [False, True])
def test_subset_pair_forces_split_the_full_forces(self_gravity):
    # the pairs of a subset (both sides, each pair once) and the remaining pairs each
    # conserve momentum and energy, and the subset's own particles get their full force
    gas = _random_gas()
    hy = Hydro(SPHParams(n_neighbours=64), None, get_units("iau"), self_gravity=self_gravity)
    if self_gravity:
        gas.zeta[:] = np.random.default_rng(1).uniform(-0.1, 0.0, gas.n)
    hy.compute(gas)
    full_acc, full_du = gas.acc.copy(), gas.du.copy()
    m = _members(gas)
    acc, du = np.empty_like(gas.acc), np.empty(gas.n)
    hy.subset(gas, None, SimpleNamespace(members=m, exclude=None, update=None), acc, du,
              update=False)
    # the members' totals are the full pass's to round-off (pairs of two members are summed
    # once, so in another order than the full pass's; measured ~2e-16 of the largest term)
    np.testing.assert_allclose(acc[m], full_acc[m], rtol=0, atol=1e-14 * np.abs(full_acc).max())
    np.testing.assert_allclose(du[m], full_du[m], rtol=0, atol=1e-14 * np.abs(full_du).max())
    touched = np.any(acc != 0.0, axis=1)
    assert touched.sum() > 2 * m.size, "the members' neighbours receive their side"
    rest_acc, rest_du = full_acc - acc, full_du - du
    for a, d in ((acc, du), (rest_acc, rest_du)):
        force = gas.mass[:, None] * a
        assert np.all(np.abs(force.sum(axis=0)) < 1e-13 * np.abs(full_acc * gas.mass[:, None])
                      .sum(axis=0)), "momentum"
        if not self_gravity:
            # (the softening grad-h terms belong to the gravitational energy)
            de = np.sum(gas.mass * (np.einsum("ij,ij->i", gas.vel, a) + d))
            scale = np.sum(gas.mass * (np.abs(np.einsum("ij,ij->i", gas.vel, full_acc))
                                       + np.abs(full_du)))
            assert abs(de) < 1e-12 * scale, "energy rate"
    # particles that no member reaches are untouched
    r = np.linalg.norm(gas.pos[:, None, :] - gas.pos[None, m, :], axis=2)
    reach = 2.0 * np.maximum(gas.h[:, None], gas.h[None, m])
    far = np.all(r >= reach, axis=1)
    assert far.sum() > gas.n // 2
    assert np.all(acc[far] == 0.0) and np.all(du[far] == 0.0)
    assert np.all(np.any(acc[~far] != 0.0, axis=1))


def _walk_forces(gas, hy):
    """The tree-walk force pass (each particle its own side of its pairs) on gas's state."""
    from hybrid.sph.forces import hydro_forces
    from hybrid.tree import build_tree
    acc, du, vsig = np.empty_like(gas.acc), np.empty(gas.n), np.empty(gas.n)
    p = hy.p
    hydro_forces(build_tree(gas.pos), gas.pos, gas.vel, gas.mass, gas.h, gas.rho, gas.omega,
                 gas.pressure, gas.cs, gas.divv, gas.curlv, hy.box, hy.kid, p.av_alpha,
                 p.av_beta, p.balsara, hy.visc, acc, du, vsig,
                 zeta=gas.zeta if hy.self_gravity else None)
    return acc, du, vsig


def test_density_pass_lists_are_the_gather_neighbours():
    gas = _random_gas()
    n = gas.n
    rows, count = np.empty((n, n), np.int32), np.empty(n, np.int32)
    compute_density(gas.pos, gas.mass, gas.h, kid=KID, n_ngb=64, lists=(rows, count))
    r = np.linalg.norm(gas.pos[:, None, :] - gas.pos[None, :, :], axis=2)
    for i in range(n):
        expected = np.flatnonzero((r[i] < 2.0 * gas.h[i]) & (r[i] > 0.0))
        assert count[i] == expected.size
        assert np.array_equal(np.sort(rows[i, :count[i]]), expected)
    with pytest.raises(ValueError, match="all particles"):
        compute_density(gas.pos, gas.mass, gas.h, kid=KID, n_ngb=64, lists=(rows, count),
                        active=np.ones(n, np.bool_))


@pytest.mark.parametrize("self_gravity", [False, True])
def test_list_driven_force_pass_equals_the_tree_walk(self_gravity):
    # Hydro.compute hands the density pass's lists to the force pass, which sums each pair
    # once (both sides); the tree walk sums each side separately: same forces to round-off,
    # the same signal speeds to the bit
    gas = _random_gas()
    hy = Hydro(SPHParams(n_neighbours=64), None, get_units("iau"), self_gravity=self_gravity)
    if self_gravity:
        gas.zeta[:] = np.random.default_rng(1).uniform(-0.1, 0.0, gas.n)
    hy.compute(gas)
    assert hy._count.max() <= hy._row_len, "this pass used the lists"
    acc, du, vsig = _walk_forces(gas, hy)
    np.testing.assert_allclose(gas.acc, acc, rtol=0, atol=1e-13 * np.abs(acc).max())
    np.testing.assert_allclose(gas.du, du, rtol=0, atol=1e-13 * np.abs(du).max())
    assert np.array_equal(hy.vsig, vsig)


def test_overlong_lists_fall_back_to_the_walk_then_grow():
    # h clamped to a floor well above the free h: ~3x the neighbours the rows are sized
    # for; that pass walks the tree, the next one has rows long enough
    gas = _random_gas()
    free = gas.copy()
    Hydro(SPHParams(n_neighbours=64), None, get_units("iau")).compute(free)
    hy = Hydro(SPHParams(n_neighbours=64, hfloor=float(1.5 * np.median(free.h))), None,
               get_units("iau"))
    row_len = hy._row_len
    for _ in range(2):
        hy.compute(gas)
        acc, du, vsig = _walk_forces(gas, hy)
        np.testing.assert_allclose(gas.acc, acc, rtol=0, atol=1e-13 * np.abs(acc).max())
        np.testing.assert_allclose(gas.du, du, rtol=0, atol=1e-13 * np.abs(du).max())
    assert hy._row_len > row_len, "the first pass found rows too short for its lists"
    assert hy._count.max() <= hy._row_len, "the second pass used the lists"


def test_the_levels_pair_forces_partition_the_subsets_pairs():
    # the Bridge's levels (hybrid.bridge): F_m, the pairs of level m's particles with no
    # particle of a faster level, summed over the levels, are the pairs of all the fast
    # particles, and each F_m conserves momentum
    gas = _random_gas()
    hy = Hydro(SPHParams(n_neighbours=64), None, get_units("iau"))
    hy.compute(gas)
    m = _members(gas, n_members=60)
    level = np.zeros(gas.n, np.int8)
    level[m] = np.random.default_rng(3).integers(1, 4, m.size)
    acc_all, du_all = np.empty_like(gas.acc), np.empty(gas.n)
    hy.subset(gas, None, SimpleNamespace(members=m, exclude=None, update=None), acc_all,
              du_all, update=False)
    acc_sum, du_sum = np.zeros_like(gas.acc), np.zeros(gas.n)
    for lv in (1, 2, 3):
        acc, du = np.empty_like(gas.acc), np.empty(gas.n)
        view = SimpleNamespace(members=np.flatnonzero(level == lv),
                               exclude=np.flatnonzero(level > lv), update=None)
        hy.subset(gas, None, view, acc, du, update=False)
        force = gas.mass[:, None] * acc
        assert np.all(np.abs(force.sum(axis=0)) < 1e-13 * np.abs(force).sum(axis=0)), lv
        # a faster level's particles get nothing from this level's pairs... except their
        # pairs with it, which are theirs: nothing at all
        assert not np.any(acc[level > lv]), lv
        acc_sum += acc
        du_sum += du
    np.testing.assert_allclose(acc_sum, acc_all, rtol=0, atol=1e-13 * np.abs(acc_all).max())
    np.testing.assert_allclose(du_sum, du_all, rtol=0, atol=1e-13 * np.abs(du_all).max())


def test_subset_update_refits_and_matches_a_full_pass():
    # after a move, the members' density and forces on the refitted tree equal a full pass
    gas = _random_gas()
    hy = Hydro(SPHParams(n_neighbours=64), None, get_units("iau"))
    hy.compute(gas)
    m = _members(gas)
    gas.pos += 0.02 * np.random.default_rng(2).normal(size=gas.pos.shape)
    h_before = gas.h.copy()
    acc, du = np.empty_like(gas.acc), np.empty(gas.n)
    hy.subset(gas, None, SimpleNamespace(members=m, exclude=None, update=m), acc, du)
    others = np.setdiff1d(np.arange(gas.n), m)
    assert np.array_equal(gas.h[others], h_before[others]), "only the members are updated"
    ref = gas.copy()
    ref.h[:] = h_before
    Hydro(SPHParams(n_neighbours=64), None, get_units("iau")).compute(ref)
    np.testing.assert_allclose(gas.rho[m], ref.rho[m], rtol=1e-12)
    np.testing.assert_allclose(gas.h[m], ref.h[m], rtol=1e-12)
    # the members' forces: their own rho/P are current, the neighbours' from the old pass,
    # so compare with a full pass given the same per-particle state
    ref2 = gas.copy()
    hy2 = Hydro(SPHParams(n_neighbours=64), None, get_units("iau"))
    from hybrid.sph.forces import hydro_forces
    from hybrid.tree import build_tree
    hydro_forces(build_tree(ref2.pos), ref2.pos, ref2.vel, ref2.mass, ref2.h, ref2.rho,
                 ref2.omega, ref2.pressure, ref2.cs, ref2.divv, ref2.curlv, np.zeros(3),
                 hy2.kid, 1.0, 2.0, True, 0, ref2.acc, ref2.du, np.empty(ref2.n))
    np.testing.assert_allclose(acc[m], ref2.acc[m], rtol=1e-12, atol=1e-14 * np.abs(acc).max())
    np.testing.assert_allclose(du[m], ref2.du[m], rtol=1e-12, atol=1e-14 * np.abs(du).max())


def test_predicted_density_follows_the_continuity_equation():
    # A disordered clump in the flow v = (gamma x^2, 0, 0) (compression and expansion that
    # change along each path; x(t) = x0 / (1 - gamma x0 t)): the density and h drifted from
    # one summation (Hydro.predict_density, used for the fast particles' neighbours on the
    # Bridge's substeps) match a new summation at the moved positions to O(tau^2) particle
    # by particle, far better than the stale values, and P follows through the EOS. The
    # drift uses the summation's own rate, -rho div v / Omega, so the bias of the SPH div v
    # estimator on a disordered set (0.88 of the flow's value in a homologous flow here)
    # does not enter.
    rng = np.random.default_rng(5)
    pos = rng.normal(size=(3000, 3)) * np.array([1.0, 0.7, 0.5])
    gamma = 0.3
    vel = np.zeros_like(pos)
    vel[:, 0] = gamma * pos[:, 0] ** 2
    gas = GasState(pos=pos, vel=vel, mass=np.full(len(pos), 1.0 / len(pos)),
                   u=np.full(len(pos), 1.0), h=np.full(len(pos), 0.2))
    hy = Hydro(SPHParams(n_neighbours=64), None, get_units("iau"))
    hy.compute(gas)
    rho0, h0 = gas.rho.copy(), gas.h.copy()
    inner = np.flatnonzero(np.linalg.norm(pos / np.array([1.0, 0.7, 0.5]), axis=1) < 1.0)
    errors = []
    for tau in (0.2, 0.1):
        moved_pos = pos.copy()
        moved_pos[:, 0] = pos[:, 0] / (1.0 - gamma * pos[:, 0] * tau)
        moved = GasState(pos=moved_pos, vel=vel, mass=gas.mass, u=gas.u, h=h0.copy())
        hy.compute(moved)
        pred = gas.copy()
        hy.predict_density(pred, inner, rho0[inner], h0[inner], tau)
        err = np.abs(pred.rho[inner] / moved.rho[inner] - 1.0)
        stale = np.abs(rho0[inner] / moved.rho[inner] - 1.0)
        assert np.median(err) < 0.1 * np.median(stale)
        assert np.median(np.abs(pred.h[inner] / moved.h[inner] - 1.0)) < 0.1 * np.median(stale)
        assert np.allclose(pred.pressure[inner], (2.0 / 3.0) * pred.rho[inner] * gas.u[inner],
                           rtol=1e-12)
        errors.append(np.median(err))
    assert errors[0] / errors[1] > 3.0, "the drift's error is second order in tau"


@pytest.mark.parametrize("n, n_ngb, lx", [(3000, 40, 1.0), (1000, 40, 0.45)])
def test_periodic_density_and_lists_match_brute_force_minimum_image(n, n_ngb, lx):
    # the density pass stages each leaf's candidates with one period shift per node
    # (hybrid.tree.neighbours.stage_candidates) and takes the minimum image per pair only
    # when boxes plus reach come near half a period: the first case (kernels ~0.1 of the
    # box) is mostly the former, the second (a narrow x period, 2h ~ 0.4 of it) the latter
    from hybrid.kernels import kernel_w_np
    rng = np.random.default_rng(11)
    box = np.array([lx, 1.0, 1.0])
    # clustered along y so that leaves (and h) differ in size across the box
    pos = (rng.random((n, 3)) - 0.5) * box
    pos[:, 1] = 0.5 * np.tanh(3.0 * pos[:, 1]) / np.tanh(1.5)
    pos -= box * np.floor(pos / box + 0.5)
    mass = rng.uniform(0.5, 1.5, n) / n
    h = np.full(n, 0.1)
    rows, count = np.empty((n, 400), np.int32), np.empty(n, np.int32)
    rho, *_ = compute_density(pos, mass, h, kid=KID, n_ngb=n_ngb, box=box, lists=(rows, count))
    d = pos[:, None, :] - pos[None, :, :]
    d -= box * np.round(d / box)
    r = np.linalg.norm(d, axis=2)
    assert 2.0 * h.max() < 0.5 * lx  # one image of each pair within the kernel
    for i in range(n):
        inside = r[i] < 2.0 * h[i]
        expected = np.flatnonzero(inside & (np.arange(n) != i))
        assert count[i] == expected.size
        assert np.array_equal(np.sort(rows[i, :count[i]]), expected)
        rho_i = np.sum(mass[inside] * kernel_w_np(r[i, inside], h[i], KID))
        assert rho[i] == pytest.approx(rho_i, rel=1e-12)


@pytest.mark.parametrize("kid", [0, 1])
def test_full_pass_and_subset_pass_agree_to_the_bit(kid):
    # a pass over all particles reads the neighbours from tree-ordered copies, a pass over
    # some (active) from the arrays themselves (hybrid.sph.density.compute_density): the
    # same neighbours in the same order, so the same sums to the bit, and the subset's
    # particles outside the set keep their values
    gas = _random_gas(seed=5, n=800)
    pos, vel, mass = gas.pos, gas.vel, gas.mass
    h0 = np.full(gas.n, 0.3)
    h_full, z_full = h0.copy(), np.zeros(gas.n)
    full = compute_density(pos, mass, h_full, kid=kid, n_ngb=64, vel=vel, zeta=z_full)
    active = np.ones(gas.n, bool)
    h_sub, z_sub = h0.copy(), np.zeros(gas.n)
    sub = compute_density(pos, mass, h_sub, kid=kid, n_ngb=64, vel=vel, zeta=z_sub,
                          active=active)
    assert np.array_equal(h_full, h_sub)
    assert np.array_equal(z_full, z_sub)
    for a, b in zip(full[:4], sub[:4]):
        assert np.array_equal(a, b)
    some = np.arange(gas.n) % 3 == 0
    h_some = h0.copy()
    h_some[~some] = h_full[~some]
    out = tuple(np.full(gas.n, -1.0) for _ in range(4))
    compute_density(pos, mass, h_some, kid=kid, n_ngb=64, vel=vel, active=some, out=out)
    assert np.array_equal(h_some, h_full)
    for a, b in zip(full[:4], out):
        assert np.array_equal(a[some], b[some]) and np.all(b[~some] == -1.0)

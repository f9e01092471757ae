"""Softened gravity: kernel integrals, direct summation, Barnes-Hut tree against direct."""
import math

import numpy as np
import pytest
from scipy.integrate import quad

from hybrid.gravity.direct import direct_gravity
from hybrid.gravity.near import subset_near_gravity, switch
from hybrid.gravity.tree import tree_gravity
from hybrid.sph.density import compute_density
from hybrid.kernels import _f, _g, force_factor, potential_factor, w_unit
from hybrid.tree import build_tree
from hybrid.scene import GravityParams


@pytest.mark.parametrize("kid", [0, 1])
@pytest.mark.parametrize("s", [0.05, 0.3, 0.5, 0.77, 0.999])
def test_softening_polynomials_are_the_kernel_integrals(kid, s):
    f = 4 * math.pi * quad(lambda t: w_unit(t, kid) * t * t, 0, s, points=[0.5],
                           epsabs=1e-15, epsrel=1e-13)[0]
    g = f / s + 4 * math.pi * quad(lambda t: w_unit(t, kid) * t, s, 1, points=[0.5],
                                   epsabs=1e-15, epsrel=1e-13)[0]
    assert _f(s, kid) == pytest.approx(f, rel=1e-11, abs=1e-13)
    assert _g(s, kid) == pytest.approx(g, rel=1e-11)


@pytest.mark.parametrize("kid", [0, 1])
def test_softened_gravity_is_newtonian_outside_the_kernel_and_continuous(kid):
    h = 0.3
    for r in (0.6, 0.9, 5.0):
        assert force_factor(r, h, kid) == pytest.approx(r**-3, rel=1e-12)
        assert potential_factor(r, h, kid) == pytest.approx(1 / r, rel=1e-12)
    below = 0.6 * (1 - 1e-9)
    assert force_factor(below, h, kid) == pytest.approx(0.6**-3, rel=1e-7)
    assert potential_factor(below, h, kid) == pytest.approx(1 / 0.6, rel=1e-7)
    # finite at r = 0, and the small-r branch joins the polynomial
    assert force_factor(1.19e-6, h, kid) == pytest.approx(force_factor(1.21e-6, h, kid),
                                                          rel=1e-6)


def _star_like(n, seed=1):
    rng = np.random.default_rng(seed)
    r = rng.random(n) ** 2  # rho ~ r^-2.5: h varies by ~30x
    v = rng.normal(size=(n, 3))
    pos = r[:, None] * v / np.linalg.norm(v, axis=1)[:, None]
    mass = np.full(n, 1.0 / n)
    h = np.full(n, 0.05)
    compute_density(pos, mass, h, kid=0, n_ngb=128)
    return pos, mass, h


def test_direct_summation_conserves_momentum():
    pos, mass, h = _star_like(2000)
    acc, _ = direct_gravity(pos, mass, h, 0)
    force = mass[:, None] * acc
    assert np.all(np.abs(force.sum(axis=0)) < 1e-13 * np.abs(force).sum(axis=0))


def test_tree_matches_direct_summation_at_default_theta():
    pos, mass, h = _star_like(8000)
    tree = build_tree(pos)
    a0, p0 = direct_gravity(pos, mass, h, 0)
    a, p = tree_gravity(tree, pos, mass, h, 0)  # theta 0.5, quadrupole (the defaults)
    err = np.linalg.norm(a - a0, axis=1) / np.linalg.norm(a0, axis=1)
    rms = np.sqrt(np.mean(err**2))
    assert rms <= 2e-3, f"RMS relative force error {rms:.2e}"
    e0, e = 0.5 * np.sum(mass * p0), 0.5 * np.sum(mass * p)
    assert e == pytest.approx(e0, rel=1e-3)
    # quadrupole terms help: monopole only is worse
    am, _ = tree_gravity(tree, pos, mass, h, 0, 0.5, False)
    rms_m = np.sqrt(np.mean((np.linalg.norm(am - a0, axis=1)
                             / np.linalg.norm(a0, axis=1))**2))
    assert rms < rms_m


def _pairs(pos, mass, h, kid=0, n_ngb=128):
    """h solved again (in place) and the density pass's gather lists at it."""
    n = pos.shape[0]
    rows, count = np.empty((n, n), np.int32), np.empty(n, np.int32)
    compute_density(pos, mass, h, kid=kid, n_ngb=n_ngb, lists=(rows, count))
    return rows, count


def _clamped_newtonian(pos, mass, h):
    """What the pair-list walk sums at theta = 0, in float64 by brute force: every other
    particle as a point mass, the separation clamped from below at the target's own h;
    also the sum of the terms' sizes (float32's error is relative to it)."""
    d = pos[:, None, :] - pos[None, :, :]
    r = np.maximum(np.sqrt(np.einsum("ijk,ijk->ij", d, d)), h[:, None])
    np.fill_diagonal(r, np.inf)
    term = mass[None, :, None] * d / r[..., None] ** 3
    return -term.sum(axis=1), -(mass[None, :] / r).sum(axis=1), np.linalg.norm(term, axis=2).sum(1)


@pytest.mark.parametrize("kid", [0, 1])
def test_pair_softening_completes_the_clamped_sum_to_direct_summation(kid):
    # the bookkeeping, in float64: the walk's clamped Newtonian sum plus the pair lists'
    # corrections (each pair in a kernel once, both sides) is direct summation to round-off;
    # a pair missed or counted twice would be off by its softening
    from hybrid.gravity.tree import _soft_pairs
    from hybrid.parallel import PASS_ITEMS, add_items
    pos, mass, h = _star_like(1500)
    rows, count = _pairs(pos, mass, h, kid, 64)
    assert count.min() > 0
    a, p, _ = _clamped_newtonian(pos, mass, h)
    n = mass.shape[0]
    acc_p, pot_p = np.empty((PASS_ITEMS, n, 3)), np.empty((PASS_ITEMS, n))
    _soft_pairs(rows, count, pos, mass, h, kid, acc_p, pot_p)
    add_items(acc_p, a)
    add_items(pot_p, p)
    a0, p0 = direct_gravity(pos, mass, h, kid)
    assert np.max(np.linalg.norm(a - a0, axis=1) / np.linalg.norm(a0, axis=1)) < 1e-12
    np.testing.assert_allclose(p, p0, rtol=1e-12)
    # and one pair left out of the lists shows (the check can fail): in row i, its
    # closest partner j > i (a pair i takes: j, seeing the lower index i, leaves it)
    i = int(np.argmax(count))
    row = rows[i, :count[i]]
    later = np.nonzero(row > i)[0]
    q = later[np.argmin(np.linalg.norm(pos[row[later]] - pos[i], axis=1))]
    row[q], row[-1] = row[-1], row[q]
    count[i] -= 1
    _soft_pairs(rows, count, pos, mass, h, kid, acc_p, pot_p)
    a, p, _ = _clamped_newtonian(pos, mass, h)
    add_items(acc_p, a)
    assert np.max(np.linalg.norm(a - a0, axis=1) / np.linalg.norm(a0, axis=1)) > 1e-9


@pytest.mark.parametrize("kid", [0, 1])
def test_pair_list_walk_fully_opened_is_direct_summation_to_float32(kid):
    # theta = 0 opens every node: the float32 walk sums all pairs (clamped) and the lists
    # add each softened pair's difference in float64 -> direct summation, to float32's
    # round-off relative to the sum of the terms' sizes (eps = 6e-8; measured 2026-12-18:
    # median 6.6e-8, max 5.9e-6, the max at a dense centre where a close pair's separation
    # is ~1e-2 of its group's extent, which float32's offsets resolve to 6e-8 of)
    pos, mass, h = _star_like(1500)
    pairs = _pairs(pos, mass, h, kid, 64)
    a0, p0 = direct_gravity(pos, mass, h, kid)
    a, p = tree_gravity(build_tree(pos), pos, mass, h, kid, theta=0.0, pairs=pairs)
    _, _, size = _clamped_newtonian(pos, mass, h)
    err = np.linalg.norm(a - a0, axis=1) / size
    assert np.median(err) < 3e-7
    assert err.max() < 3e-5
    np.testing.assert_allclose(p, p0, rtol=2e-6)


def test_point_mass_walk_with_pair_softening_is_at_least_as_accurate():
    # at the default theta, the softening from the pairs (every pair in a kernel exactly)
    # and the float32 sums against the float64 walk that softens its own near pairs
    pos, mass, h = _star_like(8000)
    pairs = _pairs(pos, mass, h)
    tree = build_tree(pos)
    a0, p0 = direct_gravity(pos, mass, h, 0)
    errs = []
    for kw in ({}, {"pairs": pairs}):
        a, p = tree_gravity(tree, pos, mass, h, 0, **kw)
        err = np.linalg.norm(a - a0, axis=1) / np.linalg.norm(a0, axis=1)
        errs.append((np.sqrt(np.mean(err**2)), np.percentile(err, 99), err.max()))
        assert 0.5 * np.sum(mass * p) == pytest.approx(0.5 * np.sum(mass * p0), rel=1e-3)
    (rms_kernel, p99_kernel, max_kernel), (rms_pairs, p99_pairs, max_pairs) = errs
    # measured 2026-12-18: rms 1.40e-4 against 3.53e-4, 99th percentile 4.3e-4 against
    # 8.7e-4, max 2.1e-3 against 2.4e-3
    assert rms_pairs < rms_kernel
    assert p99_pairs < p99_kernel
    assert max_pairs < max_kernel
    with pytest.raises(ValueError, match="incomplete"):
        tree_gravity(tree, pos, mass, h, 0, pairs=(pairs[0][:, :5], pairs[1]))


def test_relative_opening_criterion_converges_to_direct_summation():
    # the relative criterion holds each node's dropped (octupole) term below alpha |a_ref|:
    # the whole error distribution follows alpha down to direct summation
    pos, mass, h = _star_like(8000)
    tree = build_tree(pos)
    a0, p0 = direct_gravity(pos, mass, h, 0)
    g0 = np.linalg.norm(a0, axis=1)
    # a_ref as the gravity stage gives it: |a| of an earlier (here: geometric) pass
    a_geo, _ = tree_gravity(tree, pos, mass, h, 0)
    a_ref = np.linalg.norm(a_geo, axis=1)
    # the rms error falls with every decade of alpha, at least 3x per decade once the criterion
    # sets the error (below 1e-3; at 1e-2 the conditions b_max < d_min and the kernel
    # radii accept fewer nodes than alpha alone would). Measured rms for alpha = 1e-2 ..
    # 1e-6: 8.2e-4, 4.7e-4, 1.2e-4, 1.8e-6 (walk groups of <= 24 particles; 7.3e-4, 4.6e-4,
    # 1.2e-4, 1.8e-6 with <= 48; 1.03e-3, 4.9e-4, 1.2e-4, 1.8e-6 with the leaves as groups)
    rms_last = np.inf
    for alpha in (1e-2, 1e-3, 1e-4, 1e-6):
        # theta = 1: the relative test alone (the angle's cap does not bind)
        a, p = tree_gravity(tree, pos, mass, h, 0, theta=1.0, alpha=alpha, a_ref=a_ref)
        err = np.linalg.norm(a - a0, axis=1) / g0
        rms = np.sqrt(np.mean(err**2))
        assert err.max() < 10 * alpha, f"alpha {alpha}: max error {err.max():.2e}"
        if alpha < 1e-3:
            assert rms < 0.3 * rms_last * (alpha / alpha_last) / 0.1, (alpha, rms, rms_last)
        else:
            assert rms < rms_last
        rms_last, alpha_last = rms, alpha
        if alpha == 1e-3:  # as accurate as theta = 0.5 (rms <= 2e-3)
            assert rms <= 2e-3
            assert 0.5 * np.sum(mass * p) == pytest.approx(0.5 * np.sum(mass * p0), rel=1e-3)
    # the scene default (gravity.alpha) beats theta = 0.5 in the median and in the tail
    # (here, at 0bbfecc: 99th percentile 4.6e-4 against 8.7e-4; on the relaxed N = 1e4
    # thesis star with the pair lists 4.1e-4 against 2.7e-3, docs/accuracy.md)
    g = GravityParams()
    a, _ = tree_gravity(tree, pos, mass, h, 0, theta=g.theta, alpha=g.alpha, a_ref=a_ref)
    err = np.linalg.norm(a - a0, axis=1) / g0
    err_geo = np.linalg.norm(a_geo - a0, axis=1) / g0
    assert np.median(err) < np.median(err_geo)
    assert np.percentile(err, 99) < 0.8 * np.percentile(err_geo, 99)
    # with the angle as a cap the walk opens every node either test alone would open: no
    # less accurate than the relative test alone
    a1, _ = tree_gravity(tree, pos, mass, h, 0, theta=1.0, alpha=g.alpha, a_ref=a_ref)
    err1 = np.linalg.norm(a1 - a0, axis=1) / g0
    assert np.percentile(err, 99) <= np.percentile(err1, 99)
    assert np.sqrt(np.mean(err**2)) <= np.sqrt(np.mean(err1**2))
    # an angle above 1 does not let the relative test accept a node around the group
    a15, _ = tree_gravity(tree, pos, mass, h, 0, theta=1.5, alpha=g.alpha, a_ref=a_ref)
    np.testing.assert_array_equal(a15, a1)
    with pytest.raises(ValueError, match="a_ref"):
        tree_gravity(tree, pos, mass, h, 0, alpha=1e-3)
    with pytest.raises(ValueError, match="a_ref"):
        tree_gravity(tree, pos, mass, h, 0, alpha=1e-3, a_ref=np.full(len(mass), np.nan))
    # a_ref = 0 at a particle: no node is accepted for its leaf, its sums are direct
    zero = a_ref.copy()
    k = int(np.argmax(g0))
    zero[k] = 0.0
    a, _ = tree_gravity(tree, pos, mass, h, 0, alpha=1e-3, a_ref=zero)
    assert np.linalg.norm(a[k] - a0[k]) < 1e-12 * g0[k]


def _stage(opening, tree, **params):
    """A gravity stage without the net-force removal, walking ``tree`` (in a run the hydro
    stage provides the tree and pair lists of its density pass)."""
    from types import SimpleNamespace

    from hybrid.gravity.self_gravity import SelfGravity

    neighbours = SimpleNamespace(tree=tree, pair_lists=lambda: None)
    return SelfGravity(GravityParams(zero_net_force=False, opening=opening, **params), 0,
                       neighbours)


def _gas(n):
    """The particles of _star_like(n) as a GasState at rest."""
    from hybrid.state import GasState

    pos, mass, h = _star_like(n)
    return GasState(pos=pos, vel=np.zeros_like(pos), mass=mass, u=np.ones(len(mass)), h=h)


def test_gravity_stage_takes_the_first_reference_from_a_pass_by_angle():
    gas = _gas(3000)
    pos, mass, h = gas.pos, gas.mass, gas.h
    tree = build_tree(pos)
    stage = _stage("relative", tree)
    # no |a| yet: a pass by angle gives it, and the first pass is already relative
    stage.compute(gas)
    a_geo, _ = tree_gravity(tree, pos, mass, h, 0)
    g_geo = np.sqrt(np.einsum("ij,ij->i", a_geo, a_geo))
    a_rel, _ = tree_gravity(tree, pos, mass, h, 0, alpha=stage.p.alpha, a_ref=g_geo)
    assert np.array_equal(gas.acc, a_rel)
    assert not np.array_equal(a_rel, a_geo)
    np.testing.assert_allclose(stage.g_ref, np.linalg.norm(a_rel, axis=1), rtol=1e-14)
    # later passes compare with the last pass's |a|
    g_ref = stage.g_ref.copy()
    gas.acc[:] = 0.0
    stage.compute(gas)
    a2, _ = tree_gravity(tree, pos, mass, h, 0, alpha=stage.p.alpha, a_ref=g_ref)
    assert np.array_equal(gas.acc, a2)
    # geometric: by angle throughout
    gas.acc[:] = 0.0
    _stage("geometric", tree).compute(gas)
    assert np.array_equal(gas.acc, a_geo)


def test_energy_diagnostic_comes_from_a_tighter_walk(scenes_dir):
    # the step's potential at theta 0.5 (and the relative criterion's, which bounds force
    # errors, not potential errors) is off by more than the energy diagnostic may drift:
    # E_pot comes from a walk by gravity.energy_theta at the same state, closer to direct
    # summation than the step's own potential
    import hybrid

    gas = _gas(8000)
    pos, mass, h = gas.pos, gas.mass, gas.h
    tree = build_tree(pos)
    _, p0 = direct_gravity(pos, mass, h, 0)
    e_direct = 0.5 * np.sum(mass * p0)
    _, p_e = tree_gravity(tree, pos, mass, h, 0, 0.2)
    e_tight = 0.5 * np.sum(mass * p_e)
    for opening in ("relative", "geometric"):
        stage = _stage(opening, tree)
        stage.compute(gas)
        assert stage.energy(gas) == e_tight
        e_last = stage.last_pass_energy(gas)
        assert e_last == 0.5 * np.sum(mass * gas.pot)  # the pass's own potential
        assert abs(e_tight - e_direct) < 0.2 * abs(e_last - e_direct)
    # energy_theta = 0: the geometric pass's own potential, no extra walk; the relative
    # criterion's from a pass by theta
    _, p_geo = tree_gravity(tree, pos, mass, h, 0)
    e_geo = 0.5 * np.sum(mass * p_geo)
    geo = _stage("geometric", tree, energy_theta=0.0)
    geo.compute(gas)
    assert geo.energy(gas) == 0.5 * np.sum(mass * gas.pot) == e_geo
    rel = _stage("relative", tree, energy_theta=0.0)
    rel.compute(gas)
    assert rel.energy(gas) == e_geo
    # an energy_theta at or above theta adds nothing
    assert _stage("geometric", tree, theta=0.3, energy_theta=0.3).energy(gas) == (
        _stage("geometric", tree, theta=0.3).last_pass_energy(gas))
    # the driver's diagnostic does this on the tree and pair lists of the last full pass
    scene = hybrid.Scene.from_toml(scenes_dir / "star.toml", [
        "star.n_particles=2000", "star.relax=false", "gravity.opening=relative"])
    sim = hybrid.Simulation(scene).step().step()
    g = sim.gas
    tree = build_tree(g.pos)
    _, p_geo = tree_gravity(tree, g.pos, g.mass, g.h, sim.hydro.kid, 0.2,
                            pairs=sim.hydro.pair_lists())
    e_expected = 0.5 * np.sum(g.mass * p_geo)
    assert sim.measure()["e_pot"] == pytest.approx(e_expected, rel=1e-13)
    assert sim.measure()["e_pot"] != 0.5 * np.sum(g.mass * g.pot)


def test_uniform_sphere_potential_energy():
    # uniform sphere M = R = 1: E_pot = -3/5 G M^2 / R
    rng = np.random.default_rng(7)
    n = 20000
    pos = rng.uniform(-1, 1, size=(3 * n, 3))
    pos = pos[np.linalg.norm(pos, axis=1) < 1.0][:n]
    mass = np.full(len(pos), 1.0 / len(pos))
    h = np.full(len(pos), 0.05)
    tree = build_tree(pos)
    compute_density(pos, mass, h, kid=0, n_ngb=128, tree=tree)
    _, pot = tree_gravity(tree, pos, mass, h, 0)
    e_pot = 0.5 * np.sum(mass * pot)
    assert e_pot == pytest.approx(-0.6, rel=1e-2)


def test_softening_grad_h_terms_conserve_energy():
    """-sum m v.(a_grav + a_zeta) equals dE_pot/dt with h following rho (finite difference):
    the zeta terms (Price & Monaghan 2007 eq. 25) make adaptive softening conservative."""
    from hybrid.sph.forces import hydro_forces

    rng = np.random.default_rng(2)
    n = 800
    pos = rng.normal(size=(n, 3))
    vel = rng.normal(size=(n, 3))
    m = np.full(n, 1.0 / n)

    def e_pot(p):
        # h converged far below the shift eps, so the difference quotient sees h(rho) and
        # not where the solver stopped
        h = np.full(n, 0.2)
        compute_density(p, m, h, kid=0, n_ngb=64, tol=1e-13)
        acc, phi = direct_gravity(p, m, h, 0)
        return 0.5 * np.sum(m * phi), acc

    _, a_grav = e_pot(pos)
    eps = 1e-6
    rate = (e_pot(pos + eps * vel)[0] - e_pot(pos - eps * vel)[0]) / (2 * eps)
    h, zeta = np.full(n, 0.2), np.zeros(n)
    rho, om, dv, cv, tree = compute_density(pos, m, h, kid=0, n_ngb=64, zeta=zeta, tol=1e-13)
    a_zeta, du, vs = np.zeros((n, 3)), np.zeros(n), np.zeros(n)
    zero = np.zeros(n)
    hydro_forces(tree, pos, vel, m, h, rho, om, zero, zero, dv, cv, np.zeros(3), 0, 0.0, 0.0,
                 False, 0, a_zeta, du, vs, zeta=zeta)
    power = -np.sum(m * np.einsum("ij,ij->i", vel, a_grav + a_zeta))
    without = -np.sum(m * np.einsum("ij,ij->i", vel, a_grav))
    assert power == pytest.approx(rate, rel=1e-6)
    assert abs(without / rate - 1) > 1e-2  # the terms matter at this level


def _near_reference(pos, mass, h, kid, members, radius):
    """sum over pairs with a member of S(r; R, 2R) F_ij, R = the larger member radius."""
    n = pos.shape[0]
    rad = np.zeros(n)
    rad[members] = radius[members]
    acc = np.zeros((n, 3))
    for i in range(n):
        for j in range(i + 1, n):
            big = max(rad[i], rad[j])
            if big == 0.0:
                continue
            d = pos[i] - pos[j]
            r = math.sqrt(d @ d)
            s = switch(r, big, 2 * big)
            f = s * 0.5 * (force_factor(r, h[i], kid) + force_factor(r, h[j], kid))
            acc[i] -= mass[j] * f * d
            acc[j] += mass[i] * f * d
    return acc


def test_switch_is_smooth_and_bounded():
    r = np.linspace(0.0, 3.0, 3001)
    s = np.array([switch(x, 1.0, 2.0) for x in r])
    assert s[r <= 1.0].min() == 1.0 and s[r >= 2.0].max() == 0.0
    assert np.all(np.diff(s) <= 0.0)
    # S' and S'' vanish at both ends of the shell (no kick when a pair crosses it)
    for edge in (1.0, 2.0):
        for e in (1e-4, -1e-4):
            assert abs(switch(edge + e, 1.0, 2.0) - switch(edge, 1.0, 2.0)) < 1e-10


@pytest.mark.parametrize("kid", [0, 1])
def test_near_field_gravity_of_a_subset_is_the_switched_pair_sum(kid):
    # Members with their own radii, pairs of two members counted once, both sides of every
    # pair: the sum equals the brute-force pair sum and conserves momentum to round-off.
    rng = np.random.default_rng(7)
    n = 500
    pos = rng.normal(size=(n, 3)) * np.array([1.0, 0.6, 0.3])
    mass = rng.uniform(0.5, 1.5, n) / n
    h = rng.uniform(0.05, 0.3, n)
    members = np.sort(rng.choice(n, 40, replace=False))
    radius = np.zeros(n)
    radius[members] = rng.uniform(0.1, 0.8, members.size)
    radius[members[:4]] = 0.5   # ties between members
    acc = np.zeros((n, 3))
    subset_near_gravity(build_tree(pos), members, radius, pos, mass, h, kid, acc)
    ref = _near_reference(pos, mass, h, kid, members, radius)
    scale = np.abs(ref).max()
    assert np.abs(acc - ref).max() < 1e-12 * scale
    assert np.abs(mass @ acc).max() < 1e-14 * (mass @ np.abs(acc)).max()
    # with radii beyond the cloud it is every pair with a member: the exact softened force
    radius[members] = 100.0
    acc = np.zeros((n, 3))
    subset_near_gravity(build_tree(pos), members, radius, pos, mass, h, kid, acc)
    full, _ = direct_gravity(pos, mass, h, kid)
    assert np.abs(acc[members] - full[members]).max() < 1e-12 * np.abs(full).max()


def test_near_field_gravity_by_levels_partitions_the_subsets_pairs():
    # the Bridge's levels (hybrid.bridge): each level's members with the faster levels
    # excluded; with one radius for all (so that no pair's radius depends on which of its
    # particles sums it) the levels' sums add up to the whole subset's, and each conserves
    # momentum
    rng = np.random.default_rng(8)
    n = 400
    pos = rng.normal(size=(n, 3))
    mass = rng.uniform(0.5, 1.5, n) / n
    h = rng.uniform(0.05, 0.3, n)
    members = np.sort(rng.choice(n, 60, replace=False))
    level = np.zeros(n, np.int8)
    level[members] = rng.integers(1, 4, members.size)
    radius = np.where(level > 0, 0.6, 0.0)
    tree = build_tree(pos)
    whole = np.zeros((n, 3))
    subset_near_gravity(tree, members, radius, pos, mass, h, 0, whole)
    total = np.zeros((n, 3))
    for lv in (1, 2, 3):
        acc = np.zeros((n, 3))
        subset_near_gravity(tree, np.flatnonzero(level == lv), radius, pos, mass, h, 0, acc,
                            exclude=np.flatnonzero(level > lv))
        assert np.abs(mass @ acc).max() < 1e-14 * (mass @ np.abs(acc)).max(), lv
        assert not np.any(acc[level > lv]), lv
        total += acc
    assert np.abs(total - whole).max() < 1e-13 * np.abs(whole).max()


def test_near_field_gravity_refuses_a_member_without_radius():
    pos = np.random.default_rng(1).normal(size=(50, 3))
    with pytest.raises(ValueError, match="switching radius"):
        subset_near_gravity(build_tree(pos), np.array([3, 4]), np.zeros(50), pos,
                            np.ones(50), np.full(50, 0.1), 0, np.zeros((50, 3)))


def test_the_refinement_multipole_is_the_far_field_multipole():
    """The walk's two copies of the multipole sum (the far field's and the per-particle
    refinement's, hybrid.gravity.tree) give the same field to round-off."""
    from hybrid.gravity.tree import _multipole, _node_multipole, node_moments

    pos, mass, h = _star_like(2000)
    tree = build_tree(pos)
    mn, com, quad, _, _ = node_moments(pos, mass, h, tree.perm, tree.start, tree.end,
                                       tree.left, tree.right, tree.lo, tree.hi)
    rng = np.random.default_rng(3)
    for node in rng.choice(tree.n_nodes, 50, replace=False):
        x = com[node] + rng.normal(0.0, 5.0, 3)
        a = np.array(_node_multipole(x[0], x[1], x[2], node, mn, com, quad, True))
        b = np.array(_multipole(*(x - com[node]), mn[node], *quad[node]))
        np.testing.assert_allclose(a, b, rtol=1e-13, atol=1e-15 * np.abs(a).max())
        mono = np.array(_node_multipole(x[0], x[1], x[2], node, mn, com, quad, False))
        np.testing.assert_allclose(mono, _multipole(*(x - com[node]), mn[node], *np.zeros(6)),
                                   rtol=1e-14)


@pytest.mark.parametrize("seed", [0, 1])
def test_removal_change_on_a_tree_equals_the_direct_loop_and_a_new_summation(seed):
    """removal_change's changed pairs found on a tree (a symmetric search to 2 max(h_old,
    h_new) of either side) are those of its O(N n_changed) loop: the two agree to round-off,
    and both turn the old forces into a new direct summation of the gas left."""
    from hybrid.gravity.direct import removal_change

    rng = np.random.default_rng(seed)
    n = 600
    pos = rng.normal(0.0, 1.0, (n, 3))
    mass = rng.uniform(0.5, 1.5, n) / n
    h_old = rng.uniform(0.05, 0.4, n)
    gone = rng.choice(n, 3, replace=False)
    keep = np.setdiff1d(np.arange(n), gone)
    changed = np.sort(rng.choice(keep.size, 40, replace=False))
    h_new = h_old[keep].copy()
    h_new[changed] *= rng.uniform(1.0, 1.3, changed.size)   # the neighbours' h grows
    acc0, pot0 = direct_gravity(pos, mass, h_old, 0)
    expect_acc, expect_pot = direct_gravity(pos[keep], mass[keep], h_new, 0)
    results = []
    for tree in (None, build_tree(pos[keep])):
        acc, pot = acc0[keep].copy(), pot0[keep].copy()
        removal_change(pos[keep], mass[keep], h_old[keep], h_new, changed, pos[gone],
                       mass[gone], h_old[gone], 0, acc, pot, tree=tree)
        results.append((acc, pot))
    scale_a, scale_p = np.abs(expect_acc).max(), np.abs(expect_pot).max()
    for acc, pot in results:
        assert np.abs(acc - expect_acc).max() < 1e-12 * scale_a
        assert np.abs(pot - expect_pot).max() < 1e-12 * scale_p
    assert np.abs(results[0][0] - results[1][0]).max() < 1e-13 * scale_a
    # the test can fail: without the changed pairs the forces are off by far more
    acc, pot = acc0[keep].copy(), pot0[keep].copy()
    removal_change(pos[keep], mass[keep], h_old[keep], h_old[keep], changed, pos[gone],
                   mass[gone], h_old[gone], 0, acc, pot, tree=build_tree(pos[keep]))
    assert np.abs(acc - expect_acc).max() > 1e-6 * scale_a

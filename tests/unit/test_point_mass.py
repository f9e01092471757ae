"""Gas <-> point-mass coupling forces and proximity limits (hybrid.gravity.point_mass)."""
import numpy as np
import pytest

from hybrid.gravity.point_mass import point_mass_forces, point_mass_timestep
from hybrid.kernels import KERNEL_IDS


def _setup(n=3000, seed=2):
    rng = np.random.default_rng(seed)
    pos = rng.normal(0.0, 1.0, (n, 3))
    mass = rng.uniform(0.5, 1.5, n) / n
    pm_pos = np.array([[0.3, -0.2, 0.1], [2.0, 1.0, -1.0]])
    pm_mass = np.array([15.0, 1.2])
    pm_soft = np.array([0.2, 0.0])
    return pos, mass, pm_pos, pm_mass, pm_soft


@pytest.mark.parametrize("kernel", ["wendland_c4", "cubic_spline"])
def test_coupling_conserves_momentum_and_is_newtonian_outside(kernel):
    pos, mass, pm_pos, pm_mass, pm_soft = _setup()
    kid = KERNEL_IDS[kernel]
    acc = np.zeros_like(pos)
    pm_acc, pot, energy = point_mass_forces(pos, mass, pm_pos, pm_mass, pm_soft, kid, acc)
    total = mass @ acc + pm_mass @ pm_acc
    scale = np.sum(mass * np.linalg.norm(acc, axis=1))
    assert np.all(np.abs(total) < 1e-13 * scale)
    assert energy == pytest.approx(np.sum(mass * pot), rel=1e-13)
    # beyond 2 eps the force is Newtonian
    d = pos[:, None, :] - pm_pos[None]
    r = np.linalg.norm(d, axis=2)
    newton = -(pm_mass[None, :, None] * d / r[..., None] ** 3).sum(axis=1)
    far = np.all(r > 2 * pm_soft[None], axis=1)
    assert far.sum() > 100 and (~far).sum() > 10
    np.testing.assert_allclose(acc[far], newton[far], rtol=1e-12)
    # inside the softening of point mass 0 its pull is weaker than Newtonian, and finite
    near = r[:, 0] < 2 * pm_soft[0]
    a0 = np.zeros_like(pos)
    point_mass_forces(pos, mass, pm_pos[:1], pm_mass[:1], pm_soft[:1], kid, a0)
    newton0 = pm_mass[0] / r[near, 0] ** 2
    assert np.all(np.linalg.norm(a0[near], axis=1) <= newton0 * (1 + 1e-12))
    assert np.all(np.isfinite(a0))


def test_coupling_force_is_minus_gradient_of_potential():
    pos, mass, pm_pos, pm_mass, pm_soft = _setup(n=200)
    pos = pm_pos[0] + 0.25 * (pos / np.linalg.norm(pos, axis=1)[:, None]) * \
        np.linspace(0.05, 1.5, len(pos))[:, None]  # many inside the 2 eps = 0.4 softening
    kid = KERNEL_IDS["wendland_c4"]
    acc = np.zeros_like(pos)
    _, pot, _ = point_mass_forces(pos, mass, pm_pos, pm_mass, pm_soft, kid, acc)
    eps = 1e-6
    for ax in range(3):
        dp = pos.copy()
        dp[:, ax] += eps
        dm = pos.copy()
        dm[:, ax] -= eps
        _, pp, _ = point_mass_forces(dp, mass, pm_pos, pm_mass, pm_soft, kid, np.zeros_like(pos))
        _, pm, _ = point_mass_forces(dm, mass, pm_pos, pm_mass, pm_soft, kid, np.zeros_like(pos))
        np.testing.assert_allclose(acc[:, ax], -(pp - pm) / (2 * eps), rtol=1e-6, atol=1e-6)


def test_proximity_timestep():
    pos = np.array([[1.0, 0.0, 0.0], [0.0, 5.0, 0.0]])
    vel = np.array([[0.0, 2.0, 0.0], [0.0, 0.0, 0.0]])
    dt = point_mass_timestep(pos, vel, np.zeros((1, 3)), np.zeros((1, 3)), np.array([4.0]),
                             np.array([0.0]), 0)
    # particle 0: r / v = 0.5, sqrt(r / a) = sqrt(1 / 4) = 0.5; particle 1: sqrt(125 / 4)
    assert dt == pytest.approx(0.5, rel=1e-14)
    # inside the softening r is replaced by eps: no collapse of the step at r -> 0
    dt_soft = point_mass_timestep(np.array([[1e-8, 0, 0]]), np.array([[1.0, 0, 0]]),
                                  np.zeros((1, 3)), np.zeros((1, 3)), np.array([4.0]),
                                  np.array([0.5]), 0)
    assert dt_soft > 0.1


def _starsmasher_pair(r2, hp_i, hp_j, amj):
    """StarSmasher's cpu_grav.f (nkernel = 0, cubic spline) for one pair, transcribed: the
    acceleration factor gacc (g_i += gacc (x_j - x_i)) and the potential gpot of i due to
    j, each the mean of the two particles' softened kernels (its 12-digit coefficients)."""
    rinv = 1 / np.sqrt(r2)
    mrinv1 = rinv * amj
    mrinv3 = rinv * rinv * mrinv1
    twohpi, twohpj = 2 * hp_i, 2 * hp_j
    if r2 >= max(twohpi**2, twohpj**2):
        return mrinv3, -mrinv1
    out_acc, out_pot = 0.0, 0.0
    for twoh in (twohpi, twohpj):
        qq = np.sqrt(r2) / twoh
        q2, q3, invq = qq * qq, qq**3, 1 / qq
        if qq < 0.5:
            acc = 10.666666666667 + q2 * (32.0 * qq - 38.4)
            pot = -2.8 + q2 * (5.333333333333 + q2 * (6.4 * qq - 9.6))
        else:
            acc = (21.333333333333 - 48.0 * qq + 38.4 * q2 - 10.666666666667 * q3
                   - 0.066666666667 * invq**3)
            pot = (-3.2 + 0.066666666667 * invq + q2 * (10.666666666667 + qq * (
                -16.0 + qq * (9.6 - 2.133333333333 * qq))))
        g = 1.0 if r2 <= twoh**2 else 0.0
        mj1 = amj / twoh
        mj2 = mj1 / twoh**2
        out_acc += 0.5 * (g * mj2 * acc + (1 - g) * mrinv3)
        out_pot += 0.5 * (g * mj1 * pot + (g - 1) * mrinv1)
    return out_acc, out_pot


def test_averaged_softening_equals_starsmasher_cpu_grav():
    """gravity.point_mass_softening = "average": the BH (h_BH = hco = 1 Rsun) and a gas
    particle of its own h, as StarSmasher's direct gravity sums them (cpu_grav.f), to its
    coefficients' 12 digits; inside, outside and across both kernels."""
    rng = np.random.default_rng(4)
    n = 2000
    pos = rng.normal(0.0, 1.5, (n, 3))
    h = rng.uniform(0.02, 2.0, n)
    mass = rng.uniform(1e-4, 1e-3, n)
    pm_pos, pm_mass, pm_soft = np.zeros((1, 3)), np.array([15.0]), np.array([1.0])
    acc = np.zeros_like(pos)
    pm_acc, pot, _ = point_mass_forces(pos, mass, pm_pos, pm_mass, pm_soft,
                                       KERNEL_IDS["cubic_spline"], acc, h=h)
    r2 = (pos**2).sum(axis=1)
    ref = np.array([_starsmasher_pair(r2[i], h[i], 1.0, 15.0) for i in range(n)])
    # a_i = gacc (x_BH - x_i) = -gacc x_i
    np.testing.assert_allclose(acc, -ref[:, :1] * pos, rtol=2e-11, atol=0)
    np.testing.assert_allclose(pot, ref[:, 1], rtol=2e-11, atol=0)
    r = np.sqrt(r2)
    assert (r < 2 * h).sum() > 100 and ((r < 2) & (r > 2 * h)).sum() > 100 and (r > 2).sum() > 100
    # the gas pulls the BH back: momentum exact
    total = mass @ acc + pm_mass @ pm_acc
    assert np.all(np.abs(total) < 1e-13 * np.sum(mass * np.linalg.norm(acc, axis=1)))


def test_rebasing_a_few_particles_h_equals_the_whole_sum_again():
    """rebase_point_mass_forces (the coupling's density_summed on a substep): the averaged
    coupling of a few particles moved to a new h, the rest untouched, equals the whole sum
    at the new h: their rows to the bit, the point masses' pull and the energy to
    round-off."""
    from hybrid.gravity.point_mass import rebase_point_mass_forces

    rng = np.random.default_rng(11)
    n = 1500
    pos = rng.normal(0.0, 1.5, (n, 3))
    h = rng.uniform(0.02, 2.0, n)
    mass = rng.uniform(1e-4, 1e-3, n)
    pm_pos = np.array([[0.0, 0.0, 0.0], [3.0, 0.5, -0.2]])
    pm_mass, pm_soft = np.array([15.0, 2.0]), np.array([1.0, 0.3])
    kid = KERNEL_IDS["cubic_spline"]
    acc = np.zeros_like(pos)
    pm_acc, pot, energy = point_mass_forces(pos, mass, pm_pos, pm_mass, pm_soft, kid, acc, h=h)
    idx = rng.choice(n, 40, replace=False)
    h_new = h.copy()
    h_new[idx] *= rng.uniform(0.7, 1.4, idx.size)
    energy += rebase_point_mass_forces(pos, mass, h[idx], h_new, idx, pm_pos, pm_mass,
                                       pm_soft, kid, acc, pot, pm_acc)
    acc_ref = np.zeros_like(pos)
    pm_ref, pot_ref, e_ref = point_mass_forces(pos, mass, pm_pos, pm_mass, pm_soft, kid,
                                               acc_ref, h=h_new)
    np.testing.assert_array_equal(acc, acc_ref)
    np.testing.assert_array_equal(pot, pot_ref)
    scale = np.abs(mass[:, None] * acc_ref).sum(axis=0).max()
    np.testing.assert_allclose(pm_acc * pm_mass[:, None], pm_ref * pm_mass[:, None],
                               rtol=0, atol=1e-14 * scale)
    assert energy == pytest.approx(e_ref, rel=1e-14)
    assert not np.allclose(pm_ref, point_mass_forces(pos, mass, pm_pos, pm_mass, pm_soft,
                                                     kid, np.zeros_like(pos), h=h)[0],
                           rtol=1e-9, atol=0)   # the change is seen


def _averaged_scene(extra=()):
    import hybrid
    from pathlib import Path

    scenes = Path(__file__).resolve().parents[2] / "data" / "scenes"
    return hybrid.Scene.from_toml(scenes / "thesis.toml", [
        "star.n_particles=300", "star.relax=false", "orbit.periastron=1.0",
        "orbit.separation=2.0", "bh.softening=1.0", "gravity.point_mass_softening=average",
        "timestep.subcycle=false", *extra])


@pytest.mark.parametrize("with_zeta", [True, False])
def test_averaged_softening_force_is_minus_the_gradient_of_the_energy(with_zeta):
    """With 1/2 [F(r, eps) + F(r, h_i)] the coupling energy depends on every h_i, and h_i on
    the neighbours' positions: the point masses' grad-h term in zeta carries that, so the
    total force on a gas particle near the BH is -grad E_pot (centred differences of the
    direct-summation energy at fixed u ~ 0, v = 0; 1e-4 of |a| measured 2026-12-17, the
    h solver's tolerance limits the differences below that). Without the term the force
    is 6-56% off the gradient."""
    import hybrid

    sim = hybrid.Simulation(_averaged_scene(["gravity.method=direct", "eos.kind=ideal"]))
    sim.stages.hydro.point_mass_zeta = with_zeta
    gas = sim.gas
    gas.vel[:] = 0.0
    gas.u[:] = 1e-14   # no pressure: the hydro pass carries only the grad-h terms

    def energy_and_acc():
        sim._slow_forces()
        sim.coupling.rebase(gas)   # the coupling at the new h (a full evaluation's order)
        sim._fast_forces()
        return (sum(s.energy(gas, sim.points) for s in sim.stages.forces),
                gas.acc + sim.coupling.acc)

    _, acc = energy_and_acc()
    d = np.linalg.norm(gas.pos - sim.points.positions()[0], axis=1)
    errors = []
    for a in np.argsort(d)[:2]:
        assert d[a] < 2.0 * min(gas.h[a], 1.0)   # inside both kernels
        for k in range(2):
            step = 1e-3
            gas.pos[a, k] += step
            e_plus, _ = energy_and_acc()
            gas.pos[a, k] -= 2 * step
            e_minus, _ = energy_and_acc()
            gas.pos[a, k] += step
            grad = -(e_plus - e_minus) / (2 * step) / gas.mass[a]
            errors.append(abs(acc[a, k] - grad) / np.abs(acc[a]).max())
    if with_zeta:
        assert max(errors) < 3e-3
    else:
        assert max(errors) > 0.05


def test_averaged_softening_conserves_energy_at_second_order():
    """The BH (h_BH = 1) inside a small unrelaxed star, one global step, 0.4 t_unit: max
    |dE/E| 1.42e-4 at sph.courant 0.3 and 3.6e-5 at 0.15 (second order; measured 2026-12-22,
    `python benchmarks/accuracy/averaged_softening.py`), against 0.14 without the grad-h term
    and 3.6e-4 / 1.1e-4 while the coupling read h drifted on the substeps instead of the
    step's h with the change to the new h in the closing kick (hybrid.gravity.coupling)."""
    import hybrid

    errors = []
    for courant in (0.3, 0.15):
        sim = hybrid.Simulation(_averaged_scene([f"sph.courant={courant}", "run.t_end=0.4",
                                                 "output.diagnostics_dt=0.02"])).run()
        e = sim.diagnostics["e_tot"]
        errors.append(np.max(np.abs(e / e[0] - 1)))
    assert errors[0] < 2.5e-4
    assert errors[1] < 0.35 * errors[0]   # second order: 1/4; first: 1/2


@pytest.mark.parametrize("levels", [1, 4])
def test_averaged_softening_with_the_split_is_second_order(levels):
    """The same case with the fast/slow split: the particles whose kernel may reach the BH
    during the step are fast (PointMassCoupling.must_be_fast) and their part of the
    coupling follows the h they are given on each substep (density_summed): max |dE/E|
    1.98e-5 at sph.courant 0.3 and 2.9e-6 at 0.15 (measured 2026-12-22); 1.86e-4 and 4.8e-5
    with the coupling at the step's h throughout, 2.3e-3 and 1.15e-3 (first order) while
    such particles could be slow. With timestep.levels = 4 the same (at 7b7c25a 3.6e-4 and
    2.0e-4, first order: those particles, put on the finest level after the level count,
    left the coarser level empty, and the density update of a substep ending it was
    lost; hybrid.bridge.Bridge._evaluate)."""
    import hybrid

    errors = []
    for courant in (0.3, 0.15):
        sim = hybrid.Simulation(_averaged_scene([
            f"sph.courant={courant}", "run.t_end=0.4", "output.diagnostics_dt=0.02",
            "timestep.subcycle=true", f"timestep.levels={levels}"]))
        fast = []
        while sim.t < 0.4 * (1 - 1e-12):
            sim.step()
            fast.append(sim.bridge.members.size)
        assert max(fast) > 10 and min(fast) < 300   # the split is in use
        e = sim.diagnostics["e_tot"]
        errors.append(np.max(np.abs(e / e[0] - 1)))
    assert errors[0] < 4e-5
    assert errors[1] < 0.35 * errors[0]


def test_starsmasher_compact_object_limit_equals_tstep():
    """timestep.proximity = "starsmasher": StarSmasher's tstep.f loop for the compact object
    (i = ntot) over all particles j, transcribed: the smallest of our per-particle limits is
    its dt_co."""
    from hybrid.gravity.point_mass import starsmasher_timesteps

    rng = np.random.default_rng(8)
    n = 500
    x, v, a = rng.normal(0, 2, (n, 3)), rng.normal(0, 0.5, (n, 3)), rng.normal(0, 3, (n, 3))
    xb, vb, ab = np.array([0.2, -0.1, 0.0]), np.array([0.3, 0.0, 0.1]), np.array([0.5, 0, 0])
    cn5, cn6, cn7, hco = 0.02, 0.02, 4.0, 1.0
    mydt = 1e30
    for j in range(n):
        rij = (((xb - x[j]) ** 2).sum() + cn7 * hco**2) ** 0.5
        vij = (((vb - v[j]) ** 2).sum()) ** 0.5
        vdotij = (((ab - a[j]) ** 2).sum()) ** 0.5
        dtivel = cn5 * rij / vij
        dtiacc = cn6 * (rij / vdotij) ** 0.5
        mydt = min(mydt, (1.0 / dtivel + 1.0 / dtiacc) ** -1.0)
    ours = starsmasher_timesteps(x, v, a, xb[None], vb[None], ab[None], np.array([hco]),
                                 cn5, cn6, cn7)
    assert ours.min() == pytest.approx(mydt, rel=1e-13)
    assert ours.shape == (n,) and np.all(ours > 0)


def test_dynamical_limit_caps_the_compact_object_limit_by_the_wells_time():
    """timestep.dynamical_limit: each particle's limit is tstep.f's, or cn6 (r^3 / G M)^(1/2)
    where that is shorter (r^2 = d^2 + cn7 hco^2); gas that pressure holds up in the well
    (relative acceleration 0: tstep.f's dt6 infinite) gets the well's time."""
    from hybrid.gravity.point_mass import starsmasher_timesteps

    rng = np.random.default_rng(9)
    n = 400
    x, v, a = rng.normal(0, 2, (n, 3)), rng.normal(0, 0.5, (n, 3)), rng.normal(0, 3, (n, 3))
    a[:50] = 0.0   # held up: no net acceleration relative to the BH (its own is 0 here)
    xb, vb, ab = np.zeros(3), np.zeros(3), np.zeros(3)
    cn5, cn6, cn7, hco, m_bh = 0.01, 0.01, 1.0, 1.0, 15.0
    plain = starsmasher_timesteps(x, v, a, xb[None], vb[None], ab[None], np.array([hco]),
                                  cn5, cn6, cn7)
    dyn = starsmasher_timesteps(x, v, a, xb[None], vb[None], ab[None], np.array([hco]),
                                cn5, cn6, cn7, pm_mass=np.array([m_bh]), dynamical=True)
    r = np.sqrt((x * x).sum(axis=1) + cn7 * hco**2)
    well = cn6 * np.sqrt(r**3 / m_bh)
    np.testing.assert_allclose(dyn, np.minimum(plain, well), rtol=1e-14)
    # where the net acceleration vanishes only r / v limits tstep.f's step: the well's
    # time is the shorter by far, and sets the limit
    vrel = np.sqrt((v[:50] ** 2).sum(axis=1))
    np.testing.assert_allclose(plain[:50], cn5 * r[:50] / vrel, rtol=1e-14)
    assert np.all(dyn[:50] < plain[:50])
    np.testing.assert_allclose(dyn[:50], np.minimum(plain[:50], well[:50]), rtol=1e-14)
    assert np.any(dyn[50:] == plain[50:])   # where tstep.f's is shorter it stays
    with pytest.raises(ValueError, match="pm_mass"):
        starsmasher_timesteps(x, v, a, xb[None], vb[None], ab[None], np.array([hco]),
                              cn5, cn6, cn7, dynamical=True)

"""The BH as a sink (hybrid.bh.sink): Bate, Bonnell & Price 1995's checks as Phantom applies
them, the conservation of mass, momentum and angular momentum (gas + point masses + spin)
through a swallow, the energy ledger e_acc_cum, and a coupled run where gas falls in."""
from __future__ import annotations

from pathlib import Path

import numpy as np
import pytest

import hybrid
from hybrid.bh.sink import Sink, select_accreted
from hybrid.gravity.direct import direct_gravity
from hybrid.gravity.point_mass import point_mass_forces
from hybrid.kernels import KERNEL_IDS
from hybrid.nbody import PointMasses
from hybrid.scene import AccretionParams, BHParams, SceneError, SPHParams
from hybrid.sph.density import compute_density
from hybrid.sph.hydro import Hydro
from hybrid.state import GasState, RunState
from hybrid.units import get_units

SCENES = Path(__file__).resolve().parents[2] / "data" / "scenes"
KID = KERNEL_IDS["cubic_spline"]
N_NGB = 58


def _energy(gas, points, average, self_gravity=True, kid=KID):
    """Every energy of the state, evaluated independently of the sink: gas kinetic and
    internal, the direct-sum self-gravity, the coupling (hybrid.gravity.point_mass) and
    REBOUND's point-mass energy."""
    e = gas.kinetic_energy() + gas.internal_energy() + points.energy()
    if self_gravity and gas.n:
        _, pot = direct_gravity(gas.pos, gas.mass, gas.h, kid)
        e += 0.5 * float(np.sum(gas.mass * pot))
    acc = np.zeros((gas.n, 3))
    _, _, e_c = point_mass_forces(gas.pos, gas.mass, points.positions(), points.masses(),
                                  points.softenings, kid, acc,
                                  h=gas.h if average else None)
    return e + e_c


def _momenta(gas, points, run):
    m, x, v = points.masses(), points.positions(), points.velocities()
    p = (gas.mass[:, None] * gas.vel).sum(0) + (m[:, None] * v).sum(0)
    spin = np.array([run.bh_spin_x, run.bh_spin_y, run.bh_spin_z])
    l_vec = (gas.mass[:, None] * np.cross(gas.pos, gas.vel)).sum(0) \
        + (m[:, None] * np.cross(x, v)).sum(0) + spin
    return gas.mass.sum() + m.sum(), p, l_vec


def _falling_cloud(rng, n=400):
    """Gas around a 15 Msun BH at the origin (some inside r_acc = 0.5) and a 2 Msun core
    at (3, 1, 0), with velocities from bound to unbound; h from the density (N_ngb 58)."""
    pos = rng.normal(0.0, 0.8, (n, 3))
    vel = rng.normal(0.0, 2.0, (n, 3))
    mass = rng.uniform(1e-4, 1e-3, n)
    h = np.full(n, 0.3)
    compute_density(pos, mass, h, kid=KID, n_ngb=N_NGB, tol=1e-12)
    gas = GasState(pos=pos, vel=vel, mass=mass, u=rng.uniform(0.1, 1.0, n), h=h)
    points = PointMasses([15.0, 2.0], [[0.01, -0.02, 0.0], [3.0, 1.0, 0.0]],
                         [[0.1, 0.2, -0.1], [-0.5, 1.0, 0.2]], ["bh", "core"], [0.1, 0.3])
    return gas, points


@pytest.mark.parametrize("average", [False, True])
def test_swallow_conserves_mass_momentum_angular_momentum_and_books_the_energy(average):
    """Through a swallow of many particles at once: total mass, momentum and angular
    momentum (gas + point masses + the BH's spin) kept to 1e-12 of their scales, and
    e_acc_cum = E_before - E_after (E from an independent evaluation, with the h of a full
    density solve before and after) to 1e-10 of |E|: without the neighbours' softening
    jump the ledger is off by 1.6e-6 of |E| here (1.1e-4 with the averaged coupling;
    measured 2026-12-17)."""
    rng = np.random.default_rng(7)
    gas, points = _falling_cloud(rng)
    hydro = Hydro(SPHParams(kernel="cubic_spline", n_neighbours=N_NGB), None, get_units())
    sink = Sink(AccretionParams(sink=True, r_acc=0.5), BHParams(softening=0.1), hydro,
                self_gravity=True, average=average)
    run = RunState(gas=gas)
    m0, p0, l0 = _momenta(gas, points, run)
    e0 = _energy(gas, points, average)
    gone = sink.accrete(gas, points, run, dt=0.01)
    assert gone.size >= 5
    gas.reorder(np.setdiff1d(np.arange(gas.n), gone))
    m1, p1, l1 = _momenta(gas, points, run)
    p_scale = float(np.sum(gas.mass * np.linalg.norm(gas.vel, axis=1))) + 15.0 * 0.25
    assert abs(m1 - m0) <= 1e-12 * m0
    assert np.max(np.abs(p1 - p0)) <= 1e-12 * p_scale
    assert np.max(np.abs(l1 - l0)) <= 1e-12 * (p_scale * 3.0)
    assert np.linalg.norm([run.bh_spin_x, run.bh_spin_y, run.bh_spin_z]) > 1e-6
    compute_density(gas.pos, gas.mass, gas.h, kid=KID, n_ngb=N_NGB, tol=1e-12)
    e1 = _energy(gas, points, average)
    assert run.e_acc_cum == pytest.approx(e0 - e1, abs=1e-10 * abs(e0))
    assert run.m_acc_cum == pytest.approx(points.masses()[0] - 15.0, rel=1e-12)
    assert run.n_acc == gone.size
    assert sink.mdot == pytest.approx(run.m_acc_cum / 0.01, rel=1e-12)


def test_checks_of_bate_bonnell_and_price():
    """Inside f_acc r_acc: always; inside r_acc: only bound, with j^2 < G M r_acc, and more
    bound to the BH than to the other point mass; outside r_acc: never."""
    m = np.array([10.0, 10.0])
    x = np.array([[0.0, 0.0, 0.0], [1.2, 0.0, 0.0]])
    v = np.zeros((2, 3))
    r_acc, f_acc = 1.0, 0.5
    pos = np.array([
        [0.3, 0.0, 0.0],      # inner, and unbound: taken (unchecked)
        [0.0, 0.9, 0.0],      # bound, j small: taken
        [0.0, -0.9, 0.0],     # unbound (v > escape): never
        [0.0, 0.0, 0.8],      # bound but j^2 > G M r_acc: not taken
        [0.7, 0.0, 0.0],      # bound to the BH, but more bound to the core at 0.5: not
        [1.05, 0.0, 0.0],     # beyond r_acc: never
    ])
    vel = np.array([
        [0.0, 20.0, 0.0],
        [0.1, 0.0, 0.0],
        [6.0, 0.0, 0.0],      # escape speed sqrt(2 G M / r) = 4.71
        [4.0, 0.0, 0.0],      # e = 8 - 12.5 < 0, but j^2 = 10.24 > G M r_acc = 10
        [0.0, 0.0, 0.0],
        [0.0, 0.0, 0.0],
    ])
    d2 = (pos ** 2).sum(axis=1)
    got = select_accreted(pos, vel, d2, 0, m, x, v, r_acc, f_acc)
    assert got.tolist() == [0, 1]
    # the fast particle is taken nowhere inside r_acc but the inner zone
    for r in (0.55, 0.7, 0.95):
        p1 = np.array([[0.0, r, 0.0]])
        v1 = np.array([[0.0, 1.01 * np.sqrt(2 * 10.0 / r), 0.0]])
        assert select_accreted(p1, v1, (p1 ** 2).sum(1), 0, m[:1], x[:1], v[:1], r_acc,
                               f_acc).size == 0


def _fall_time_by_integration(dx, dv, mu, r_in):
    """The same time by integrating the two-body problem (scipy's DOP853 to 1e-13) to
    the crossing of r_in: independent of Kepler's equation and its branches."""
    from scipy.integrate import solve_ivp

    def f(t, y):
        r = np.linalg.norm(y[:3])
        return np.r_[y[3:], -mu * y[:3] / r ** 3]

    def cross(t, y):
        return np.linalg.norm(y[:3]) - r_in
    cross.terminal = True
    sol = solve_ivp(f, (0.0, 100.0), np.r_[dx, dv], method="DOP853", rtol=1e-13,
                    atol=1e-15, events=cross)
    return sol.t_events[0][0] if sol.t_events[0].size else np.inf


@pytest.mark.parametrize("case", ["ellipse", "hyperbola", "parabola", "radial ellipse",
                                  "radial hyperbola", "near parabola", "near-parabolic ellipse",
                                  "near-parabolic hyperbola"])
def test_fall_time_is_the_two_body_orbits(case):
    """fall_time (accretion.predict) against an integration of the orbit to 1e-10, on each
    branch of Kepler's equation and the radial and parabolic limits."""
    from hybrid.bh.sink import fall_time
    mu, r_in = 15.0, 0.8
    x = np.array([3.0, 0.4, -0.2])
    v_esc = np.sqrt(2 * mu / np.linalg.norm(x))
    radial = -x / np.linalg.norm(x)
    side = np.cross(x, [0.0, 0.0, 1.0])
    side /= np.linalg.norm(side)
    speed, tang = {"ellipse": (0.7, 0.08), "hyperbola": (1.6, 0.1), "parabola": (1.0, 0.1),
                   "radial ellipse": (0.5, 0.0), "radial hyperbola": (2.0, 0.0),
                   "near parabola": (1.0 + 1e-13, 0.1),
                   # where Kepler's equation cancels: E - sin E taken as written is off by
                   # 7e-6 / 8e-6 of the time here (2026-12-18)
                   "near-parabolic ellipse": (1.0 - 1e-11, 0.1),
                   "near-parabolic hyperbola": (1.0 + 1e-11, 0.1)}[case]
    d = radial + tang * side
    v = speed * v_esc * d / np.linalg.norm(d)
    t = fall_time(x, v, mu, r_in)
    assert np.isfinite(t) and t > 0.0
    assert t == pytest.approx(_fall_time_by_integration(x, v, mu, r_in), rel=1e-10)
    # outward, or a periapsis outside r_in: never
    assert fall_time(x, -v, mu, r_in) == np.inf
    v_wide = 0.9 * v_esc * (radial + 2.0 * side) / np.linalg.norm(radial + 2.0 * side)
    e = 0.5 * v_wide @ v_wide - mu / np.linalg.norm(x)
    j2 = np.sum(np.cross(x, v_wide) ** 2)
    assert j2 / (mu + np.sqrt(mu * mu + 2 * e * j2)) > 1.05 * r_in    # its periapsis
    assert fall_time(x, v_wide, mu, r_in) == np.inf
    assert fall_time(0.5 * x / np.linalg.norm(x), v, mu, r_in) == 0.0


def test_the_sink_predicts_a_plunge_within_the_coming_step():
    """With a horizon (accretion.predict: the coming step), a particle far outside r_acc
    that would cross f_acc r_acc within it is taken, and not with a horizon a hair shorter
    than its fall; a faster one in the same place is taken, one moving out is not, and the
    checks inside r_acc are as without a horizon."""
    m = np.array([15.0])
    x = np.zeros((1, 3))
    v = np.zeros((1, 3))
    r_acc, f_acc = 1.0, 0.8
    pos = np.array([[3.0, 0.0, 0.0], [0.0, 3.0, 0.0], [0.0, 0.0, 3.0], [0.0, 0.9, 0.0]])
    vel = np.array([[-2.0, 0.1, 0.0], [0.0, -4.0, 0.0], [0.0, 0.0, 2.0], [0.1, 0.0, 0.0]])
    d2 = (pos ** 2).sum(axis=1)
    t_fall = _fall_time_by_integration(pos[0], vel[0], 15.0, f_acc * r_acc)
    assert _fall_time_by_integration(pos[1], vel[1], 15.0, f_acc * r_acc) < t_fall
    assert select_accreted(pos, vel, d2, 0, m, x, v, r_acc, f_acc).tolist() == [3]
    assert select_accreted(pos, vel, d2, 0, m, x, v, r_acc, f_acc,
                           horizon=t_fall * (1 - 1e-6)).tolist() == [3, 1]
    got = select_accreted(pos, vel, d2, 0, m, x, v, r_acc, f_acc,
                          horizon=t_fall * (1 + 1e-6))
    assert got.tolist() == [3, 0, 1]      # nearest first, ties in index order


def test_scene_keys_of_the_sink():
    base = ["star.n_particles=300"]
    s = hybrid.Scene.from_toml(SCENES / "thesis.toml", base + ["accretion.sink=true"])
    assert s.accretion.accretion_radius(s.bh) == pytest.approx(2 * s.bh.softening)
    assert "bh.sink" in hybrid.pipeline.build_stages(s).names()
    assert not hybrid.pipeline.build_stages(s).sink.predict
    sp = hybrid.Scene.from_toml(SCENES / "thesis.toml",
                                base + ["accretion.sink=true", "accretion.predict=true"])
    assert "coming step" in hybrid.pipeline.build_stages(sp).sink.describe()
    assert "bh.sink" not in hybrid.pipeline.build_stages(
        hybrid.Scene.from_toml(SCENES / "thesis.toml", base)).names()
    with pytest.raises(SceneError, match="accretion.rate"):
        hybrid.Scene.from_toml(SCENES / "thesis.toml", base + ["accretion.rate=sink"])
    with pytest.raises(SceneError, match="accretion.r_acc"):
        hybrid.Scene.from_toml(SCENES / "thesis.toml",
                               base + ["accretion.sink=true", "bh.softening=0"])


@pytest.mark.parametrize("predict", ["false", "true"])
def test_gas_falls_onto_the_sink(tmp_path, predict):
    """A small unrelaxed star plunges to periastron 0.3 past a BH with r_acc = 0.3: mass (gas + BH) kept to round-off, momentum to
    round-off, the BH grows by what the gas lost, the snapshots hold fewer particles, and
    e_tot + e_acc_cum varies by at most 1.38e-3 of e_acc_cum (1.5x the 9.2e-4 of a full
    force evaluation after each swallow; 1.12e-3 with the local update, 92d90b0) while
    e_tot alone moves by 90% of |E| (2026-12-18, the sink acting between steps: the
    scheme's error, 2.06e-4 / 2.25e-4 at half the Courant factor, second order; swallowing
    before the closing slow kick it was 1.7e-3 and 4.7e-4, and without the neighbours'
    softening jump in the ledger 1.1e-2 at either step). The same with accretion.predict
    (1.12e-3, 77 swallowed either way)."""
    from hybrid.io.snapshot import read_snapshot

    sets = ["star.n_particles=300", "star.relax=false", "orbit.periastron=0.3",
            "orbit.separation=5.0", "run.t_end=1.5", "output.diagnostics_dt=0.05",
            "output.snapshot_dt=0.75", "accretion.sink=true", "accretion.r_acc=0.3",
            f"accretion.predict={predict}"]
    scene = hybrid.Scene.from_toml(SCENES / "thesis.toml", sets)
    sim = hybrid.Simulation(scene, tmp_path / "run").run()
    d = sim.diagnostics
    n_acc = int(d["n_acc"][-1])
    assert n_acc > 30 and sim.gas.n == 300 - n_acc
    m_tot = sim.gas.mass.sum() + d["bh_mass"][-1]
    assert m_tot == pytest.approx(8.0 + 15.0, rel=1e-14)
    assert d["bh_mass"][-1] - 15.0 == pytest.approx(d["m_acc_cum"][-1], rel=1e-12)
    p_scale = 15.0 * np.hypot(d["bh_x"][1] - d["bh_x"][0], d["bh_y"][1] - d["bh_y"][0]) \
        / (d["t"][1] - d["t"][0])
    assert np.max(np.abs(np.c_[d["px"], d["py"], d["pz"]])) < 1e-12 * p_scale
    e = d["e_tot"] + d["e_acc_cum"]
    assert abs(d["e_acc_cum"][-1]) > 0.5 * abs(e[0])
    assert np.ptp(e) < 1.5 * 9.2e-4 * abs(d["e_acc_cum"][-1])
    snaps = sorted((tmp_path / "run" / "snapshots").glob("snap_*.h5"))
    assert read_snapshot(snaps[-1])["gas"]["Masses"].shape[0] == sim.gas.n


def test_sink_rate_powers_the_feedback():
    """accretion.rate = "sink": Mdot_BH = min(swallowed mass per step, alpha_E Mdot_Edd),
    whatever the Bondi-Hoyle rate at the BH; "bondi" ignores the sink."""
    rng = np.random.default_rng(3)
    gas, _ = _falling_cloud(rng, n=200)
    gas.rho[:], gas.pressure[:], gas.cs[:] = 1.0, 0.1, 0.4
    points = PointMasses([15.0], [[0.0, 0.0, 0.0]], [[0.0, 0.0, 0.0]], ["bh"], [0.1])
    for rate, mdot_sink, expect in (("sink", 1e-14, "sink"), ("sink", 1.0, "edd"),
                                    ("bondi", 1e-14, "bondi")):
        scene = hybrid.Scene.from_toml(SCENES / "thesis.toml", [
            "accretion.model=T", "accretion.sink=true", f"accretion.rate={rate}",
            "sph.kernel=cubic_spline"])
        st = hybrid.pipeline.build_stages(scene)
        st.sink.mdot = mdot_sink
        gas.du[:] = 0.0
        st.accretion.compute(gas, points)
        fb = st.accretion
        assert fb.mdot_bondi > fb.mdot_edd > 1e-14
        want = {"sink": mdot_sink, "edd": fb.mdot_edd, "bondi": fb.mdot_edd}[expect]
        assert fb.mdot_bh == pytest.approx(want, rel=1e-15)


@pytest.mark.parametrize("method", ["direct", "tree"])
def test_forces_after_a_swallow_are_those_of_a_new_evaluation(method):
    """The driver's update after a swallow (Simulation._forces_without: each slow stage's
    before_removal / after_removal) gives the forces a full evaluation of the gas that is
    left gives: the hydro's pairs, the densities, h, the feedback heating, and the direct
    self-gravity and its potential to round-off; with the tree, to the walk's error on the
    three gone particles' pull."""
    rng = np.random.default_rng(11)
    gas, _ = _falling_cloud(rng)
    points = PointMasses([15.0], [[0.01, -0.02, 0.0]], [[0.1, 0.2, -0.1]], ["bh"], [0.1])
    scene = hybrid.Scene.from_toml(SCENES / "thesis.toml", [
        "accretion.model=PK", "accretion.sink=true", "sph.kernel=cubic_spline",
        f"sph.n_neighbours={N_NGB}", f"gravity.method={method}"])

    def evaluate(stages, g):
        for stage in stages.slow:
            stage.compute(g, points)

    st = hybrid.pipeline.build_stages(scene)
    evaluate(st, gas)
    assert st.accretion.edot_fb > 0.0 and np.count_nonzero(gas.du_fb) > 5
    assert all(s.LOCAL_REMOVAL for s in st.slow)
    d2 = ((gas.pos - points.positions()[0]) ** 2).sum(axis=1)
    gone = np.sort(np.argsort(d2)[[0, 1, 5]])   # three of the gas nearest the BH
    keep = np.setdiff1d(np.arange(gas.n), gone)
    fresh = gas.copy()
    fresh.reorder(keep)
    new = hybrid.pipeline.build_stages(scene)
    if method == "tree":
        new.gravity.g_ref = st.gravity.g_ref[keep].copy()  # the same relative criterion
    evaluate(new, fresh)

    near = st.hydro.density_neighbours(gas, gone)
    assert 10 < near.sum() < 200
    for stage in st.slow:
        stage.before_removal(gas, points, gone, near)
    gas.reorder(keep)
    for stage in st:
        stage.reorder(keep)
    near = np.flatnonzero(near[keep])
    for stage in st.slow:
        stage.after_removal(gas, points, near, keep)

    assert np.allclose(gas.h, fresh.h, rtol=1e-12, atol=0.0)
    assert np.allclose(gas.rho, fresh.rho, rtol=1e-12, atol=0.0)
    assert np.abs(gas.du_fb - fresh.du_fb).max() <= 1e-12 * np.abs(fresh.du_fb).max()
    assert np.abs(gas.du - fresh.du).max() <= 1e-12 * np.abs(fresh.du).max()
    scale = np.abs(fresh.acc).max()
    # the tree: a new walk has a walk's error on the gone particles' pull too, which the
    # local update takes out exactly (measured 4e-8 of max |a| here, 2026-12-18; the walk's
    # own error against direct summation is 2.4e-4)
    tol = 1e-12 if method == "direct" else 1e-6
    assert np.abs(gas.acc - fresh.acc).max() <= tol * scale
    if method == "direct":
        assert np.abs(gas.pot - fresh.pot).max() <= 1e-12 * np.abs(fresh.pot).max()


def test_the_driver_updates_the_forces_and_the_split_after_a_swallow():
    """Simulation._forces_without against removing the gas and evaluating everything
    again, at the state the first evaluation was made at (t = 0): the slow forces with the
    split's fast part put back, the coupling, the split's levels and step; direct gravity,
    so to round-off. (The signal speeds are the last pass's, a gone neighbour's included,
    so a step could only come out shorter; here it is the same.)"""
    sets = ["star.n_particles=300", "star.relax=false", "orbit.periastron=0.3",
            "orbit.separation=0.6", "accretion.sink=true", "accretion.r_acc=0.3",
            "gravity.method=direct", "accretion.model=PK"]
    sims = [hybrid.Simulation(hybrid.Scene.from_toml(SCENES / "thesis.toml", sets), None)
            for _ in range(2)]
    for sim in sims:
        sim._start()
    gas = sims[0].state.gas
    bh = sims[0].points.positions()[sims[0].points.index("bh")]
    gone = np.sort(np.argsort(((gas.pos - bh) ** 2).sum(axis=1))[:4])
    keep = np.setdiff1d(np.arange(gas.n), gone)
    assert sims[0].bridge.state.members.size > 0   # the split is active
    sims[0]._forces_without(gone, keep)
    sims[1]._take(keep)
    sims[1]._forces()
    (a, sa), (b, sb) = [(s.state.gas, s.bridge.state) for s in sims]
    assert np.array_equal(a.ids, b.ids)
    full_a, full_b = a.acc + sa.acc_fast, b.acc + sb.acc_fast
    assert np.abs(full_a - full_b).max() <= 1e-12 * np.abs(full_b).max()
    du_a, du_b = a.du + sa.du_fast, b.du + sb.du_fast
    assert np.abs(du_a - du_b).max() <= 1e-12 * np.abs(du_b).max()
    assert np.array_equal(sims[0].coupling.acc, sims[1].coupling.acc)
    assert np.array_equal(sa.level, sb.level)
    assert sa.dt_next == pytest.approx(sb.dt_next, rel=1e-12)
    assert sa.dt_sub_next == pytest.approx(sb.dt_sub_next, rel=1e-12)


def test_a_sink_that_swallows_all_the_gas_stops_the_run_clearly(tmp_path):
    """r_acc larger than the star, everything inside f_acc r_acc: the first step takes all
    the gas, and the run stops with a clear error and a crash snapshot."""
    scene = hybrid.Scene.from_toml(SCENES / "thesis.toml", [
        "star.n_particles=300", "star.relax=false", "orbit.separation=5.0",
        "accretion.sink=true", "accretion.r_acc=100", "accretion.f_acc=1.0"])
    sim = hybrid.Simulation(scene, tmp_path / "run")
    with pytest.raises(FloatingPointError, match="swallowed all the gas"):
        sim.run(t_end=0.1)
    assert (tmp_path / "run" / "snapshots" / "crash.h5").is_file()

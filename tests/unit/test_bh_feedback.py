"""The accretion-feedback layer (hybrid.bh): the thesis's numbers, the deposition against a
plain numpy transcription of the thesis's Fortran (balAV3.f, Seitanakis 2019 appendix),
the sum rule sum_i m_i du_fb,i = Edot_fb on random sets, and the edge cases."""
import math
from pathlib import Path

import numpy as np
import pytest
from hypothesis import given, settings, strategies as st

import hybrid
from hybrid.bh.feedback import MODELS
from hybrid.bh.rates import eddington_rate, feedback_luminosity
from hybrid.bh.stage import AccretionFeedback
from hybrid.kernels import KERNEL_IDS
from hybrid.nbody import PointMasses
from hybrid.state import GasState
from hybrid.units import get_units

ACTIVE = [name for name, m in MODELS.items() if m.ACTIVE]
SCENES = Path(__file__).resolve().parents[2] / "data" / "scenes"


# -- the thesis's numbers ------------------------------------------------------------------
@pytest.mark.parametrize("constants, alpha_edd, mdot_g_s, edot_l", [
    ("starsmasher", 1.0, 2.0986e19, 3.9614e-8),
    ("starsmasher", 100.0, 2.0986e21, 3.9614e-6),
    ("iau", 1.0, 2.0980e19, 3.9591e-8),
])
def test_eddington_rate_and_feedback_luminosity_of_the_thesis_bh(constants, alpha_edd,
                                                                  mdot_g_s, edot_l):
    """Thesis sec. 2.2 (Mdot_Edd = 2.10e19 g/s for 15 Msun at alpha_E = 1) and eq. 2.16,
    to the digits the issue quotes (5)."""
    units = get_units(constants)
    mdot = eddington_rate(15.0, alpha_edd, 0.1, units)
    assert mdot * units.mass_rate_g_per_s == pytest.approx(mdot_g_s, rel=5e-5)
    assert feedback_luminosity(mdot, 0.1, 0.05, units) == pytest.approx(edot_l, rel=5e-5)
    if constants == "starsmasher" and alpha_edd == 1.0:
        assert mdot == pytest.approx(1.6814e-11, rel=5e-5)   # Msun per t_unit


# -- helpers -------------------------------------------------------------------------------
def _scene(model, kernel="cubic_spline", **acc):
    sets = [f"accretion.model={model}", f"sph.kernel={kernel}", "units.constants=starsmasher"]
    sets += [f"accretion.{k}={v}" for k, v in acc.items()]
    return hybrid.Scene.from_toml(SCENES / "thesis.toml", sets)


def _stage(scene):
    return AccretionFeedback(scene, get_units(scene.units.constants),
                             MODELS[scene.accretion.model], KERNEL_IDS[scene.sph.kernel])


def _random_gas(rng, n, spread=3.0, h_range=(0.2, 2.0), v_scale=0.3):
    pos = rng.normal(0.0, spread / 2, (n, 3))
    rho = rng.uniform(0.01, 2.0, n)
    p_over_rho = rng.uniform(0.01, 0.5, n)
    return GasState(pos=pos, vel=rng.normal(0.0, v_scale, (n, 3)),
                    mass=rng.uniform(1e-4, 1e-3, n), u=rng.uniform(0.1, 1.0, n),
                    h=rng.uniform(*h_range, n), rho=rho, pressure=p_over_rho * rho,
                    cs=np.sqrt(5 / 3 * p_over_rho))


def _bh(x, v=(0.0, 0.0, 0.0), m=15.0):
    return PointMasses([m], [x], [v], ["bh"], [0.1])


# -- a plain transcription of balAV3.f (PK, S, T; appendix of the thesis) ------------------
def _wtab(q2):
    """StarSmasher's cubic-spline table: W(r, h) h^3 at q^2 = r^2/h^2 (support q < 2)."""
    q = np.sqrt(q2)
    return np.where(q < 1.0, 1.0 - 1.5 * q**2 + 0.75 * q**3,
                    np.where(q < 2.0, 0.25 * (2.0 - q) ** 3, 0.0)) / math.pi


def _fortran(model, x, vx, am, hp, por2, rho, x_bh, v_bh, m_bh, units, alph, alph_e,
             eps_r=0.1, eps_f=0.05, rfb=4.0):
    """The thesis's loops, line by line in numpy, in cgs where the Fortran is in cgs."""
    gravconst, munit, runit = units.G_cgs, units.msun_g, units.rsun_cm
    crad = units.c_cm_per_s
    vunit = (gravconst * munit / runit) ** 0.5
    d2 = ((x - x_bh) ** 2).sum(axis=1)
    inside = d2 < 4 * hp**2
    wt = _wtab(d2 / hp**2) / hp**3
    rho_bh = np.sum(am * wt * inside)
    rho_rfb = np.sum((am * _wtab(d2 / (0.5 * rfb) ** 2) / hp**3)[d2 < rfb**2])
    mencl = np.sum(am[d2 <= rfb**2])
    if rho_bh > 0:
        v = (am * wt * inside) @ vx / rho_bh - v_bh
        v2 = (v @ v) * vunit**2
        cs2 = np.sum(am * wt * inside * por2 * rho) / rho_bh * (5 / 3) * vunit**2
        rho_cgs = rho_bh * munit / runit**3
        mdot_b = 4 * math.pi * alph * gravconst**2 * (m_bh * munit) ** 2 * rho_cgs / (
            (cs2 + v2) ** 1.5)
        mdot_edd = 4 * math.pi * alph_e * gravconst * (m_bh * munit) * units.m_p_g / (
            eps_r * units.sigma_T_cm2 * crad)
        mdot_bh = min(mdot_edd, mdot_b)
    else:
        mdot_b = mdot_edd = mdot_bh = 0.0
    edot = eps_r * eps_f * mdot_bh * crad**2 * runit**2.5 / (gravconst**1.5 * munit**2.5)
    udot = np.zeros(len(am))
    if model == "PK" and rho_bh > 0:
        sel = inside
        udot[sel] = edot * wt[sel] / rho_bh
    elif model == "S_thesis" and rho_rfb > 0:
        sel = d2 < rfb**2
        udot[sel] = edot * _wtab(d2[sel] / (0.5 * rfb) ** 2) / hp[sel] ** 3 / rho_rfb
    elif model == "T" and mencl > 0:
        sel = d2 < rfb**2
        udot[sel] = edot / mencl
    else:
        sel = np.zeros(len(am), bool)
    return udot, mdot_b, edot, int(sel.sum())


@pytest.mark.parametrize("model", ["PK", "S_thesis", "T"])
@pytest.mark.parametrize("seed, alpha_edd, alpha_bondi", [(1, 1.0, 100.0), (2, 100.0, 100.0),
                                                         (3, 1.0, 1e-17), (4, 100.0, 1e-15)])
def test_deposition_equals_the_thesis_fortran(model, seed, alpha_edd, alpha_bondi):
    """du_fb, Mdot_B, Edot_fb and n_fb equal balAV3.f's (transcribed above) to 1e-12. The
    thesis's alpha = 100 puts Mdot_B far above Eddington; a tiny alpha takes the other
    branch of the min (eq. 2.15)."""
    rng = np.random.default_rng(seed)
    gas = _random_gas(rng, 400)
    x_bh, v_bh = rng.normal(0.0, 1.0, 3), rng.normal(0.0, 0.3, 3)
    stage = _stage(_scene(model, alpha_edd=alpha_edd, alpha_bondi=alpha_bondi))
    stage.compute(gas, _bh(x_bh, v_bh))
    units = get_units("starsmasher")
    udot, mdot_b, edot, n_fb = _fortran(model, gas.pos, gas.vel, gas.mass, gas.h,
                                        gas.pressure / gas.rho**2, gas.rho, x_bh, v_bh, 15.0,
                                        units, alpha_bondi, alpha_edd)
    assert edot > 0 and n_fb > 0
    assert stage.mdot_bondi * units.mass_rate_g_per_s == pytest.approx(mdot_b, rel=1e-12)
    assert stage.edot_fb == pytest.approx(edot, rel=1e-12)
    assert stage.n_fb == n_fb
    np.testing.assert_allclose(gas.du_fb, udot, rtol=0, atol=1e-12 * udot.max())
    assert np.array_equal(gas.du_fb > 0, udot > 0)
    if alpha_bondi < 1:
        assert stage.mdot_bh == stage.mdot_bondi < stage.mdot_edd
    else:
        assert stage.mdot_bh == stage.mdot_edd < stage.mdot_bondi


def test_s_and_s_thesis_share_the_set_and_differ_by_the_particles_h():
    """S weights by distance alone; S_thesis also by 1/h_i^3 (its Fortran): the same heated
    set and total, and the ratio of their heating per particle is h^-3 normalised."""
    rng = np.random.default_rng(7)
    gas_s, gas_t = _random_gas(rng, 300), None
    gas_t = gas_s.copy()
    x_bh = np.array([0.3, -0.2, 0.1])
    a, b = _stage(_scene("S")), _stage(_scene("S_thesis"))
    a.compute(gas_s, _bh(x_bh))
    b.compute(gas_t, _bh(x_bh))
    assert a.n_fb == b.n_fb > 0
    assert np.array_equal(gas_s.du_fb > 0, gas_t.du_fb > 0)
    heated = gas_s.du_fb > 0
    ratio = gas_t.du_fb[heated] / gas_s.du_fb[heated]
    h3 = 1.0 / gas_s.h[heated] ** 3
    np.testing.assert_allclose(ratio / ratio[0], h3 / h3[0], rtol=1e-12)
    assert a.deposited == pytest.approx(b.deposited, rel=1e-12)


# -- the sum rule (thesis eq. 2.20) on random sets -------------------------------------------
@settings(max_examples=60, deadline=None)
@given(seed=st.integers(0, 2**31 - 1), n=st.integers(1, 80),
       model=st.sampled_from(ACTIVE), kernel=st.sampled_from(sorted(KERNEL_IDS)),
       spread=st.floats(0.1, 30.0), h_max=st.floats(0.05, 5.0),
       r_fb=st.floats(0.1, 10.0), k=st.integers(1, 100),
       fallback=st.sampled_from(["none", "PK"]))
def test_sum_rule_on_random_sets(seed, n, model, kernel, spread, h_max, r_fb, k, fallback):
    rng = np.random.default_rng(seed)
    gas = _random_gas(rng, n, spread=spread, h_range=(0.01, h_max))
    stage = _stage(_scene(model, kernel, r_fb=r_fb, k_neighbours=k, fallback=fallback))
    stage.compute(gas, _bh(rng.normal(0.0, spread / 2, 3)))
    du = gas.du_fb
    assert np.all(np.isfinite(du)) and np.all(du >= 0.0)
    assert math.isfinite(stage.mdot_bh) and math.isfinite(stage.edot_fb)
    deposited = float(np.sum(gas.mass * du))
    assert deposited == pytest.approx(stage.deposited, rel=1e-14, abs=0)
    if stage.edot_fb > 0 and (stage.n_fb > 0 or fallback == "PK"):
        # with the fallback an empty set hands Edot_fb to the kernels containing the BH,
        # never empty while the Bondi-Hoyle rate is positive
        assert abs(deposited - stage.edot_fb) <= 1e-12 * stage.edot_fb
        assert np.count_nonzero(du) <= max(stage.n_fb, stage.gas_state.n_kernels)
    else:
        assert deposited == 0.0 and not du.any()
    assert np.array_equal(gas.du, du)   # added to du/dt (eq. 2.21); the gas had du = 0


# -- edge cases ------------------------------------------------------------------------------
@pytest.mark.parametrize("model", ACTIVE)
def test_no_gas_within_reach_gives_zero_rates_and_no_heating(model):
    gas = _random_gas(np.random.default_rng(3), 50, spread=1.0, h_range=(0.1, 0.3))
    stage = _stage(_scene(model))
    stage.compute(gas, _bh([1e3, 0.0, 0.0]))
    assert stage.gas_state.rho == 0.0 and stage.gas_state.n_kernels == 0
    assert stage.mdot_bondi == stage.mdot_bh == stage.edot_fb == stage.deposited == 0.0
    assert stage.mdot_edd > 0.0   # a property of the BH alone
    assert not gas.du_fb.any() and not gas.du.any()
    # the set is empty, except K's kernel, which always holds its neighbours
    assert stage.n_fb == (50 if model == "K" else 0)


@pytest.mark.parametrize("model", ACTIVE)
def test_one_particle_containing_the_bh_takes_all_the_feedback(model):
    gas = GasState(pos=[[0.5, 0.0, 0.0]], vel=[[0.0, 0.1, 0.0]], mass=[2e-3], u=[0.5],
                   h=[1.0], rho=[0.3], pressure=[0.05], cs=[0.5])
    stage = _stage(_scene(model, alpha_edd=100.0))
    stage.compute(gas, _bh([0.0, 0.0, 0.0]))
    assert stage.n_fb == 1 and stage.edot_fb > 0
    assert gas.du_fb[0] == pytest.approx(stage.edot_fb / 2e-3, rel=1e-14)
    # one particle: rho_BH = m W(d, h), c_s^2 = 5/3 P / rho, v_rel = its velocity
    assert stage.gas_state.cs2 == pytest.approx(5 / 3 * 0.05 / 0.3, rel=1e-14)
    assert stage.gas_state.vrel2 == pytest.approx(0.01, rel=1e-14)


@pytest.mark.parametrize("model", ["S", "S_thesis", "T"])
def test_all_gas_inside_r_fb(model):
    rng = np.random.default_rng(11)
    gas = _random_gas(rng, 200, spread=0.5)
    gas.pos *= 1.0 / max(1.0, np.abs(gas.pos).max())   # |x| < sqrt(3) < R_fb = 4
    stage = _stage(_scene(model, alpha_edd=100.0))
    stage.compute(gas, _bh([0.0, 0.0, 0.0]))
    assert stage.n_fb == 200 and np.all(gas.du_fb > 0)
    if model == "T":
        np.testing.assert_allclose(gas.du_fb, stage.edot_fb / gas.mass.sum(), rtol=1e-14)
    assert abs(np.sum(gas.mass * gas.du_fb) - stage.edot_fb) <= 1e-12 * stage.edot_fb


@pytest.mark.parametrize("model", ["S", "S_thesis", "T"])
def test_an_empty_set_heats_nobody_or_falls_back_to_the_kernels_containing_the_bh(model):
    """Two particles whose kernels contain the BH from beyond R_fb = 4: the thesis's rule
    (fallback "none") deposits nothing, fallback "PK" deposits Edot_fb with PK's weights; a
    non-empty set is the model's own either way."""
    gas = GasState(pos=[[5.0, 0.0, 0.0], [0.0, 6.0, 0.0]], vel=[[0.0, 0.1, 0.0]] * 2,
                   mass=[2e-3, 1e-3], u=[0.5, 0.5], h=[3.0, 3.5], rho=[0.3, 0.2],
                   pressure=[0.05, 0.04], cs=[0.5, 0.5])
    none, fall, pk = (_stage(_scene(m, alpha_edd=100.0, **kw)) for m, kw in (
        (model, {}), (model, {"fallback": "PK"}), ("PK", {})))
    for stage in (none, fall, pk):
        stage.compute(g := gas.copy(), _bh([0.0, 0.0, 0.0]))
        stage.du_fb = g.du_fb
    assert none.edot_fb > 0 and none.n_fb == fall.n_fb == 0
    assert none.deposited == 0.0 and not none.du_fb.any()
    assert fall.deposited == pytest.approx(fall.edot_fb, rel=1e-14)
    np.testing.assert_array_equal(fall.du_fb, pk.du_fb)
    # a particle within R_fb: the set is the model's again, with or without the fallback
    gas.pos[1] = [0.0, 1.0, 0.0]
    a, b = _stage(_scene(model, alpha_edd=100.0)), _stage(_scene(model, alpha_edd=100.0,
                                                                  fallback="PK"))
    ga, gb = gas.copy(), gas.copy()
    a.compute(ga, _bh([0.0, 0.0, 0.0]))
    b.compute(gb, _bh([0.0, 0.0, 0.0]))
    assert a.n_fb == 1 and a.deposited > 0
    np.testing.assert_array_equal(ga.du_fb, gb.du_fb)


def test_k_model_kernel_holds_its_k_nearest_neighbours():
    rng = np.random.default_rng(5)
    gas = _random_gas(rng, 500)
    stage = _stage(_scene("K", k_neighbours=40, alpha_edd=100.0))
    stage.compute(gas, _bh([0.0, 0.0, 0.0]))
    d = np.linalg.norm(gas.pos, axis=1)
    nearest = np.argsort(d)[:40]
    assert stage.n_fb == 40
    assert set(np.flatnonzero(gas.du_fb > 0)) == set(nearest)


def test_sound_speed_from_the_eos_option():
    """accretion.sound_speed = "eos": <c_s^2> of the EOS instead of 5/3 <P/rho>."""
    rng = np.random.default_rng(9)
    gas = _random_gas(rng, 300)
    gas.cs *= 0.5
    a, b = _stage(_scene("PK")), _stage(_scene("PK", sound_speed="eos"))
    a.compute(gas, _bh([0.1, 0.0, 0.0]))
    b.compute(gas.copy(), _bh([0.1, 0.0, 0.0]))
    assert b.gas_state.cs2 == pytest.approx(0.25 * a.gas_state.cs2, rel=1e-12)


# -- in a run: the ledger and the snapshots ----------------------------------------------------
def test_end_step_books_the_trapezoid_of_the_deposited_rate():
    """The step's KDK kicks give the gas dt/2 (D_start + D_end), D = sum m du_fb: the ledger
    books the same (a rectangle rule would book dt D_end at a switch-on)."""
    from hybrid.state import RunState

    gas = _random_gas(np.random.default_rng(2), 100)
    stage, run = _stage(_scene("PK", alpha_edd=100.0)), RunState()
    stage.compute(gas, _bh([1e3, 0.0, 0.0]))          # start: no kernel contains the BH
    stage.compute(gas, _bh([0.0, 0.0, 0.0]))          # end of the step: heating
    d1 = stage.deposited
    assert d1 > 0
    stage.end_step(run, 0.1)
    assert run.e_fb_cum == pytest.approx(0.05 * d1, rel=1e-15)
    stage.compute(gas, _bh([0.0, 0.0, 0.0]))
    stage.end_step(run, 0.1)
    assert run.e_fb_cum == pytest.approx(0.15 * d1, rel=1e-15)


def test_ledger_closes_in_a_coupled_run(tmp_path):
    """The BH falls into a small unrelaxed star (periastron 1, from separation 5; a kernel
    reaches it in the first step), the T model at ~1e7 times Eddington's luminosity, so
    that the injected energy (2% of |E| over the run) dwarfs the scheme's own error (e_tot
    drifts by 8.5e-4 without feedback, measured 2026-12-17): e_tot - e_fb_cum follows the
    control run's e_tot to 8e-4 of the injected energy (measured 2.9e-4; booking the
    switch-on step by a rectangle rule would be 1.2e-2 off), and the snapshots carry
    FeedbackHeating (sum m du_fb = edot_fb_deposited) and the BH's AccretionRate."""
    from hybrid.io.snapshot import read_snapshot

    sets = ["star.n_particles=300", "star.relax=false", "orbit.periastron=1.0",
            "orbit.separation=5.0", "run.t_end=0.8", "output.diagnostics_dt=0.02",
            "output.snapshot_dt=0.4"]
    scene = hybrid.Scene.from_toml(SCENES / "thesis.toml", sets)
    control = hybrid.Simulation(scene).run().diagnostics
    fb = scene.with_overrides(["accretion.model=T", "accretion.alpha_edd=1e7"])
    d = hybrid.Simulation(fb, tmp_path / "run").run().diagnostics
    assert d["edot_fb"][0] == 0.0 and np.all(d["edot_fb"][1:] > 0)
    np.testing.assert_allclose(d["edot_fb_deposited"], d["edot_fb"], rtol=1e-12)
    injected = d["e_fb_cum"][-1]
    assert injected > 1e-2 * abs(d["e_tot"][0])
    drift = (d["e_tot"] - d["e_fb_cum"]) - d["e_tot"][0]
    drift_control = control["e_tot"] - control["e_tot"][0]
    assert np.max(np.abs(drift - drift_control)) < 8e-4 * injected
    snap = read_snapshot(sorted((tmp_path / "run" / "snapshots").glob("snap_*.h5"))[-1])
    g = snap["gas"]
    assert np.sum(g["Masses"] * g["FeedbackHeating"]) == pytest.approx(
        d["edot_fb_deposited"][-1], rel=1e-12)
    assert snap["bh"]["AccretionRate"][0] == pytest.approx(d["mdot_bh"][-1], rel=1e-15)

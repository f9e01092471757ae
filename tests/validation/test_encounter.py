"""Coupled BH + SPH star runs (the Bridge of hybrid.driver): the thesis encounter at low
resolution and the hard cases that must stay numerically stable (issue 5).

Every run uses an N = 500 star (relaxed once per settings and cached) and stops a few
t_unit past periastron. Each must end with finite values everywhere and no particle with
u < 0, its energy error within 2-3x of what it measured (each case's figure is quoted
beside it, measured 2026-12-16 at 093a9b7), and momentum (gas + BH) conserved to
round-off by construction (pairwise coupling forces, the tree's net force removed):
measured 2.5e-15 to 3.3e-14 of its scale, checked to 1e-13.
"""
import math

import numpy as np
import pytest

import hybrid
from hybrid.orbit import TwoBodyOrbit

N_STAR = ["star.n_particles=500", "output.diagnostics_dt=0.1", "output.snapshot_dt=1000",
          "output.checkpoint_dt=1000"]


def _run(scenes_dir, overrides, after_periastron=3.0, out=None):
    scene = hybrid.Scene.from_toml(scenes_dir / "thesis.toml", N_STAR + overrides)
    t_peri = TwoBodyOrbit.from_scene(scene).time_to_periastron
    t_end = max(t_peri, 0.0) + after_periastron
    sim = hybrid.Simulation(scene.with_overrides([f"run.t_end={t_end}"]), out)
    sim.run()
    return sim, t_peri


def _check_stable(sim, energy_tol):
    gas, d = sim.gas, sim.diagnostics
    for name, a in gas.arrays().items():
        assert np.all(np.isfinite(a)), f"non-finite gas.{name}"
    pm = sim.point_mass_state()
    assert np.all(np.isfinite(pm["positions"])) and np.all(np.isfinite(pm["velocities"]))
    assert np.all(gas.u >= 0.0)
    de = np.max(np.abs(d["e_tot"] / d["e_tot"][0] - 1.0))
    assert de < energy_tol, f"energy error {de:.2e}"
    p = np.stack([d["px"], d["py"], d["pz"]], axis=1)
    p_scale = np.sum(gas.mass * np.linalg.norm(gas.vel, axis=1)) + np.sum(
        pm["masses"] * np.linalg.norm(pm["velocities"], axis=1))
    # round-off, whose size depends on the trajectory's realisation: the deep case gave
    # 8.5e-15 (f1f6883) and 1.5e-14 with sph.courant perturbed by 1e-11 relative, 3.3e-14
    # and 1.3e-14 at 7ad2c32 (2026-12-18; the same steps and energy error to 3 digits).
    # A broken pair symmetry shows at 1e-6 and up
    assert np.max(np.abs(p - p[0])) < 1e-13 * p_scale, "linear momentum"
    return de


@pytest.mark.slow
def test_thesis_encounter_low_resolution(scenes_dir):
    # the thesis orbit (q = 3.9, a = 20, r0 = 10) with a coarse N = 500 star
    sim, t_peri = _run(scenes_dir, [])
    d = sim.diagnostics
    _check_stable(sim, energy_tol=7e-5)  # measured 2.47e-5
    # first periastron (minimum BH - densest-gas distance) at the point-mass orbit's 5.03
    t_min = d["t"][np.argmin(d["sep_core"])]
    assert abs(t_min - t_peri) < 0.3, f"periastron at {t_min:.2f}, orbit {t_peri:.2f}"
    assert abs(t_peri - 5.03) < 0.01
    # all the gas starts in the star; 3 t_unit past periastron (beta = r_t / q = 1.2) the
    # BH has stripped some: measured 6.672 Msun still bound to the star, 1.184 to the BH,
    # 0.144 unbound (1.336 for each of the 500 particles' 0.016 Msun: the last digits count
    # particles). The test allows 3 particles either way.
    assert d["m_bound_star"][0] == pytest.approx(8.0, rel=1e-12)
    assert d["m_bound_bh"][0] == 0.0 and d["m_unbound"][0] == pytest.approx(0.0, abs=1e-12)
    m_particle = 8.0 / 500
    for key, measured in (("m_bound_star", 6.672), ("m_bound_bh", 1.184), ("m_unbound", 0.144)):
        assert abs(d[key][-1] - measured) <= 3.5 * m_particle, (key, d[key][-1])


@pytest.mark.slow
@pytest.mark.parametrize("case, overrides, energy_tol", [
    # energy error measured 2026-12-16 at 093a9b7 (N = 500, to 2 t_unit past periastron)
    ("head-on", ["orbit.periastron=0.3"], 1.5e-3),                              # 5.83e-4
    ("deep", ["orbit.periastron=1.0", "bh.mass=100"], 1e-3),                    # 4.01e-4
    ("bh-inside", ["orbit.periastron=1.0", "orbit.separation=2.0"], 1.5e-3),   # 5.37e-4
    # the fast gas on levels of substeps (hybrid.bridge), 2026-12-18 at 93f4cec: 5.34e-4
    ("bh-inside-levels", ["orbit.periastron=1.0", "orbit.separation=2.0",
                          "timestep.levels=4"], 1.5e-3),
    ("parabolic", ["orbit.eccentricity=1.0"], 7e-5),                            # 2.87e-5
    ("hyperbolic", ["orbit.eccentricity=2.0"], 2e-4),                           # 8.44e-5
    ("tiny-hfloor", ["sph.hfloor=1e-4"], 7e-5),                                 # 2.47e-5
    ("large-hfloor", ["sph.hfloor=0.8"], 8e-5),                                 # 3.37e-5
    # the star's core as a softened point mass: BH and core both in REBOUND
    ("point-mass-core", ["star.core_mass=1.0", "star.core_softening=0.5"], 1.5e-4),  # 5.60e-5
])
def test_hard_cases_stay_stable(scenes_dir, case, overrides, energy_tol):
    sim, _ = _run(scenes_dir, overrides, after_periastron=2.0)
    _check_stable(sim, energy_tol)


def test_step_floor_stops_with_a_crash_snapshot(scenes_dir, tmp_path):
    scene = hybrid.Scene.from_toml(scenes_dir / "thesis.toml",
                                   N_STAR + ["run.t_end=1.0", "run.dt_floor=1.0"])
    sim = hybrid.Simulation(scene, tmp_path / "run")
    with pytest.raises(FloatingPointError, match="dt_floor"):
        sim.run()
    assert (tmp_path / "run" / "snapshots" / "crash.h5").is_file()


@pytest.mark.slow
def test_substeps_cut_the_cost_of_gas_deep_in_the_bh_well(scenes_dir):
    # The BH starts inside the star: the gas around it needs steps ~10x shorter than the
    # rest. With timestep.subcycle the coupling, that gas's hydro pairs and the near field of its
    # self-gravity take the short substeps and everything else the SPH step; the full force
    # evaluations (steps) drop several-fold while energy stays as well conserved and
    # momentum exact.
    sets = ["star.n_particles=300", "orbit.periastron=1.0", "orbit.separation=2.0",
            "run.t_end=1.0", "output.diagnostics_dt=0.1", "output.snapshot_dt=1000",
            "output.checkpoint_dt=1000"]
    runs = {}
    for sub in ("true", "false"):
        scene = hybrid.Scene.from_toml(scenes_dir / "thesis.toml",
                                       sets + [f"timestep.subcycle={sub}"])
        sim = hybrid.Simulation(scene).run()
        runs[sub] = (sim, _check_stable(sim, energy_tol=1.2e-3))
    (on, de_on), (off, de_off) = runs["true"], runs["false"]
    assert np.max(on.diagnostics["n_sub"]) > 4
    assert np.all(off.diagnostics["n_sub"] == 1)
    # measured 2026-12-16 at 093a9b7: 177 vs 1401 steps, |dE/E| 3.23e-4 vs 4.80e-4, the
    # BH's final positions 5.9e-4 Rsun apart
    assert on.state.steps < off.state.steps / 3, (on.state.steps, off.state.steps)
    assert de_on < 8e-4 and de_on < de_off, (de_on, de_off)
    # the same physics: the BH ends where it ends with one global step
    x_on, x_off = on.point_mass_state()["positions"][0], off.point_mass_state()["positions"][0]
    assert np.linalg.norm(x_on - x_off) < 1.5e-3

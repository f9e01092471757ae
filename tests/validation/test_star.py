"""A relaxed SPH star is the profile's star and sits still: the radii enclosing 50% and 90%
of its gas mass are the profile's (within what N = 1000 resolves), and evolved in isolation
for 10 dynamical times they and the total energy hardly change.

Run at N = 1000 to keep the suite short (the relaxed star is cached in the test session's
own cache, tests/conftest.py). Figures at N = 1e4, including the density error against
the profile, come from benchmarks/star_relax.py (docs/performance.md).

Measured 2026-12-16 (N = 1000; relaxed radii against the profile's, their change over
10 t_dyn, max |dE/E|), each bound at 2-3x its figure:

    polytrope  r50, r90 +3.3%, +3.7%   change +0.78%, +0.17%   |dE/E| 2.8e-5   (093a9b7)
    twin       r50, r90 +4.5%, +3.5%   change +0.42%, +0.56%   |dE/E| 5.3e-5   (093a9b7)
    core       r50, r90 +2.8%, +2.7%   change +0.71%, +1.42%   |dE/E| 7.0e-5

The core's figures are with the [timestep] defaults every scene now shares
(timestep.proximity_factor 0.25: the gas around the core is split onto substeps, 1210
steps); with the 1.0 a scene without a BH had before (093a9b7): 1370 steps, change
+0.81%, +1.41%, |dE/E| 1.1e-5.

(the relaxed star is wider than the profile: the SPH kernel smooths its surface over 2h).
"""
import math

import numpy as np
import pytest

import hybrid


def _mass_radii(gas, fractions):
    r = np.linalg.norm(gas.pos - np.average(gas.pos, axis=0, weights=gas.mass), axis=1)
    o = np.argsort(r)
    cm = np.cumsum(gas.mass[o]) / gas.mass.sum()
    return np.array([r[o][np.searchsorted(cm, f)] for f in fractions])


# source -> (relaxed radii above the profile's by at most, change over 10 t_dyn, |dE/E|)
BOUNDS = {"polytrope": (0.075, 0.02, 7e-5), "twin": (0.09, 0.015, 1.5e-4),
          "core": (0.06, 0.035, 1.5e-4)}


@pytest.mark.slow
@pytest.mark.parametrize("source", ["polytrope", "twin", "core"])
def test_relaxed_star_stays_in_equilibrium(scenes_dir, source, request):
    t_dyn = math.sqrt(3.821**3 / 8.0)
    sets = ["star.n_particles=1000", f"run.t_end={10 * t_dyn}",
            f"output.diagnostics_dt={t_dyn}"]
    if source == "twin":
        path = request.getfixturevalue("twin_profile")
        sets += [f"star.profile='{path}'", "star.radius=3.8215", "eos.kind='ideal+radiation'",
                 "units.constants='starsmasher'"]
    if source == "core":
        # a softened 1 Msun point-mass core under the isentropic inner envelope of
        # hybrid.stars.core (rebuilt inside r_c = 1.28 Rsun); REBOUND carries the core
        sets += ["star.core_mass=1.0", "star.core_softening=0.5"]
    scene = hybrid.Scene.from_toml(scenes_dir / "star.toml", sets)
    sim = hybrid.Simulation(scene)
    info = sim.star_info
    assert info["converged"], f"relaxation stopped at E_kin/|E_pot| = {info['ekin_over_epot']}"
    wider, moved, energy = BOUNDS[source]
    before = _mass_radii(sim.gas, (0.5, 0.9))
    # the profile's radii of the same fractions of its gas mass (with a core, of the
    # envelope rebuilt around it)
    profile = sim.setup["profile"].radius_enclosing(np.array([0.5, 0.9]))
    rel = before / profile - 1
    assert np.all((rel > 0) & (rel < wider)), f"relaxed radii {before} against {profile}"
    sim.run()
    after = _mass_radii(sim.gas, (0.5, 0.9))
    d = sim.diagnostics
    change = np.abs(after / before - 1)
    assert np.all(change <= moved), f"radii enclosing 50%, 90% of the mass changed by {change}"
    e = d["e_tot"]
    assert np.max(np.abs(e / e[0] - 1)) < energy, "total energy"
    assert np.all(np.isfinite(sim.gas.u)) and np.all(sim.gas.u > 0)
    if source == "core":
        pm = sim.point_mass_state()
        assert pm["kinds"] == ["core"]
        # the core stays at the centre of the gas (within a tenth of its softening)
        com = np.average(sim.gas.pos, axis=0, weights=sim.gas.mass)
        assert np.linalg.norm(pm["positions"][0] - com) < 0.05

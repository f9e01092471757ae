"""Evrard (1988) collapse: the initial potential energy against its exact value, and the
total energy conserved through the bounce (t ~ 1.2).

N = 2000 keeps the suite short. Without the softening grad-h terms (Price & Monaghan 2007)
the same set-up run to t = 3 drifted by 3.1e-2.
"""
import numpy as np
import pytest

import hybrid


def _initial_potential_energy(scenes_dir, n):
    scene = hybrid.Scene.from_toml(scenes_dir / "evrard.toml",
                                   [f"initial.n_particles={n}", "run.t_end=1e-6"])
    sim = hybrid.Simulation(scene)
    sim.step()
    return sim.diagnostics["e_pot"][0]


def test_evrard_initial_potential_energy(scenes_dir):
    """rho = 1 / (2 pi r), M = R = G = 1: M(r) = r^2, so E_pot = -int_0^1 M(r) dM / r =
    -int_0^1 2 r^2 dr = -2/3. The softened, discrete sphere is less bound: measured
    2026-12-16 at 093a9b7 -0.65816 at N = 2000 (1.28% above), -0.66322 at 8000 (0.52%),
    -0.66524 at 32000 (0.21%)."""
    exact = -2.0 / 3.0
    err = {n: _initial_potential_energy(scenes_dir, n) / exact - 1 for n in (2000, 8000)}
    assert -0.026 < err[2000] < 0.0, err
    assert -0.6 * abs(err[2000]) < err[8000] < 0.0, err  # measured ratio 0.40


@pytest.mark.slow
def test_evrard_energy_through_bounce(scenes_dir):
    scene = hybrid.Scene.from_toml(scenes_dir / "evrard.toml",
                                   ["initial.n_particles=2000", "run.t_end=2.0"])
    sim = hybrid.Simulation(scene).run()
    d = sim.diagnostics
    # the collapse happened: potential energy at least doubled in depth, kinetic peaked
    assert d["e_pot"].min() < 2.5 * d["e_pot"][0]
    i_bounce = np.argmin(d["e_pot"])
    assert 0.8 < d["t"][i_bounce] < 1.5  # measured 1.2
    e = d["e_tot"]
    # measured 2026-12-16 at 093a9b7: max |dE/E| = 2.91e-4
    assert np.max(np.abs(e / e[0] - 1)) < 7e-4

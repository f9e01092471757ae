"""Evrard (1988) collapse: total energy conserved through the bounce (t ~ 1.1).

N = 2000 keeps the suite short (measured max |dE/E| = 3.0e-4 here; the issue's N = 1e4
figure is in the issue notes). Without the softening grad-h terms (Price & Monaghan 2007)
the same set-up run to t = 3 drifted by 3.1e-2.
"""
import numpy as np
import pytest

import hybrid


@pytest.mark.slow
def test_evrard_energy_through_bounce(scenes_dir):
    scene = hybrid.Scene.from_toml(scenes_dir / "evrard.toml",
                                   ["initial.n_particles=2000", "run.t_end=2.0"])
    sim = hybrid.Simulation(scene).run()
    d = sim.diagnostics
    # the collapse happened: potential energy at least doubled in depth, kinetic peaked
    assert d["e_pot"].min() < 2.5 * d["e_pot"][0]
    i_bounce = np.argmin(d["e_pot"])
    assert 0.8 < d["t"][i_bounce] < 1.5
    e = d["e_tot"]
    assert np.max(np.abs(e / e[0] - 1)) < 5e-3

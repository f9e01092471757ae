"""The Bridge is second order: halving the step quarters the coupling error (issue 5).

A BH passes a gas sphere (N = 500 SPH star, direct-summation self-gravity so the forces are
smooth functions of the positions) on a hyperbolic orbit, periastron 5 Rsun, for 3 t_unit.
The step is set by sph.courant (every limit scales with it). With runs at C, C/2 and C/4, the
differences of the BH's final position, |x(C) - x(C/2)| / |x(C/2) - x(C/4)|, estimate 2^p for
an error ~ dt^p (Richardson), with no reference run needed. The split is on in all three
runs (up to 18 fast particles and 2-3 coupling substeps a step, measured), so this is the
order of the r-RESPA scheme, not only of the plain Bridge; and again with the fast particles
on levels of substeps of their own (timestep.levels = 4).
"""
import numpy as np
import pytest

import hybrid

BASE = ["star.n_particles=500", "output.diagnostics_dt=0.05", "output.snapshot_dt=1000",
        "output.checkpoint_dt=1000", "orbit.periastron=5.0", "orbit.eccentricity=1.5",
        "orbit.separation=7.0", "run.t_end=3.0", "gravity.method=direct"]


@pytest.mark.slow
@pytest.mark.parametrize("levels", [1, 4])
def test_bridge_is_second_order(scenes_dir, levels):
    # levels = 4: the fast particles on power-of-two levels of substeps (hybrid.bridge),
    # two of them in use in every run (measured)
    x = {}
    for c in (0.2, 0.1, 0.05):
        scene = hybrid.Scene.from_toml(scenes_dir / "thesis.toml",
                                       BASE + [f"sph.courant={c}", f"timestep.levels={levels}"])
        sim = hybrid.Simulation(scene)
        n_levels = []
        sim.add_output_callback(lambda s, row: n_levels.append(s.bridge.state.n_levels))
        sim.run()
        x[c] = sim.point_mass_state()["positions"][0]
        d = sim.diagnostics
        assert d["n_sub"].max() > 1 and d["n_fast"].max() > 0, f"no split at C = {c}"
        if levels > 1:
            assert max(n_levels) > 1, f"one level only at C = {c}"
    d1 = np.linalg.norm(x[0.2] - x[0.1])
    d2 = np.linalg.norm(x[0.1] - x[0.05])
    slope = np.log2(d1 / d2)
    # measured 2026-12-16 at 093a9b7: 1.98 (levels 1); levels 4 2026-12-18 at 93f4cec: 1.98
    assert abs(slope - 2.0) < 0.3, f"order {slope:.2f}"

"""KDK is second order: on a smooth problem the energy error scales as dt^2 (thesis Fig. 3.1)."""
import numpy as np
import pytest

import hybrid
from hybrid.scene import EOSParams, InitialParams, OutputParams, RunParams, SPHParams


def _energy_error(courant):
    scene = hybrid.Scene(initial=InitialParams(kind="wave", resolution=24, amplitude=0.05),
                         run=RunParams(t_end=0.5), output=OutputParams(diagnostics_dt=0.01),
                         sph=SPHParams(courant=courant), eos=EOSParams()).validate()
    d = hybrid.Simulation(scene).run().diagnostics
    return np.max(np.abs(d["e_tot"] - d["e_tot"][0])) / abs(d["e_tot"][0])


@pytest.mark.slow
def test_halving_the_courant_factor_quarters_the_energy_error():
    errors = np.array([_energy_error(c) for c in (0.4, 0.2, 0.1)])
    slopes = np.log2(errors[:-1] / errors[1:])
    assert np.all(np.abs(slopes - 2.0) < 0.3), f"errors {errors}, log slopes {slopes}"

"""Evrard collapse: largest total-energy error through the bounce, and when it bounces.
Same measurement as tests/validation/test_evrard.py.

    python benchmarks/accuracy/evrard_energy.py N_PARTICLES [section.key=value ...]
"""
import sys
import time
from pathlib import Path

import numpy as np

import hybrid

SCENES = Path(__file__).resolve().parents[2] / "data" / "scenes"

n = int(sys.argv[1])
sc = hybrid.Scene.from_toml(SCENES / "evrard.toml", [f"initial.n_particles={n}"] + sys.argv[2:])
t0 = time.time()
sim = hybrid.Simulation(sc).run()
d = sim.diagnostics
e = d["e_tot"]
print(f"N {n} steps {d['steps'][-1]} wall {time.time() - t0:.1f} s: max |dE/E0| "
      f"{np.max(np.abs(e / e[0] - 1)):.2e}, deepest E_pot at t = {d['t'][np.argmin(d['e_pot'])]:.2f}")

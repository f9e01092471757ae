"""Sedov blast against the similarity solution at t = 0.1: peak of the radially binned mean
density (bins 0.005), energy and momentum. Same measurement as tests/validation/test_sedov.py.

    python benchmarks/accuracy/sedov_blast.py RESOLUTION [section.key=value ...]
"""
import sys
import time
from pathlib import Path

import numpy as np

import hybrid
from hybrid.analytic.sedov import sedov_radius

SCENES = Path(__file__).resolve().parents[2] / "data" / "scenes"

res = int(sys.argv[1])
sc = hybrid.Scene.from_toml(SCENES / "sedov.toml", [f"initial.resolution={res}"] + sys.argv[2:])
t0 = time.time()
sim = hybrid.Simulation(sc).run()
g, d = sim.gas, sim.diagnostics
r = np.linalg.norm(g.pos, axis=1)
edges = np.arange(0.0, 0.5 + 1e-12, 0.005)
k = np.digitize(r, edges) - 1
ok = k < len(edges) - 1
prof = np.bincount(k[ok], g.rho[ok], len(edges) - 1) / np.maximum(
    np.bincount(k[ok], minlength=len(edges) - 1), 1)
r_peak = 0.5 * (edges[:-1] + edges[1:])[np.argmax(prof)]
r_ex = sedov_radius(sim.t)
p = np.abs([d["px"][-1], d["py"][-1], d["pz"][-1]]).max()
p_scale = np.sum(g.mass * np.linalg.norm(g.vel, axis=1))
print(f"N {g.n} steps {d['steps'][-1]} wall {time.time() - t0:.1f} s: peak {r_peak:.4f} vs "
      f"{r_ex:.4f} ({r_peak / r_ex - 1:+.2%}), dE {d['e_tot'][-1] / d['e_tot'][0] - 1:.2e}, "
      f"momentum {p / p_scale:.1e} of its scale")

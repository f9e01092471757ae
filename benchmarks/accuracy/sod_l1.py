"""Sod L1 density error at t = 0.2 over -0.4 < x < 0.4, and its split into x bins (where the
error sits). Same measurement as tests/validation/test_sod.py. Run from the repository root:

    python benchmarks/accuracy/sod_l1.py RESOLUTION [GAMMA]
"""
import sys
import time
from pathlib import Path

import numpy as np

import hybrid
from hybrid.analytic.riemann import riemann_exact

SCENES = Path(__file__).resolve().parents[2] / "data" / "scenes"

res = int(sys.argv[1])
g = float(sys.argv[2]) if len(sys.argv) > 2 else 5 / 3
sc = hybrid.Scene.from_toml(SCENES / "sod.toml", [f"initial.resolution={res}", f"eos.gamma={g}"])
t0 = time.time()
sim = hybrid.Simulation(sc).run()
gas, d = sim.gas, sim.diagnostics
x = gas.pos[:, 0]
sel = np.abs(x) < 0.4
ex, _, _ = riemann_exact(x[sel], sim.t, (1, 0, 1), (0.125, 0, 0.1), g)
err = np.abs(gas.rho[sel] - ex)
print(f"res {res} gamma {g:.4f} N {gas.n} steps {sim.state.steps} wall {time.time() - t0:.1f} s "
      f"L1 {err.mean():.5f} dE {d['e_tot'][-1] / d['e_tot'][0] - 1:.2e} px {d['px'][-1]:.1e}")
xs, n = x[sel], sel.sum()
edges = np.linspace(-0.4, 0.4, 17)
for a, b in zip(edges[:-1], edges[1:]):
    m = (xs >= a) & (xs < b)
    print(f"  [{a:+.2f},{b:+.2f}) share of L1 {err[m].sum() / n:.4f}  mean error "
          f"{err[m].mean():.4f}  n = {m.sum()}")

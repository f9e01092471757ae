"""The work done by the tree's force error on the thesis encounter: what sets issue 20's
energy floor.

Exact gravity conserves the exact energy, so with the diagnostic's E_pot accurate
(gravity.energy_theta) the drift of e_tot that no step size moves is the work of the force
error, W = integral of sum_i m_i v_i . (a_tree,i - a_direct,i) dt. This runs the thesis scene
at N particles to t_end, and at every self-gravity pass also sums the same forces directly
(hybrid.gravity.direct, O(N^2): N <= a few 1e3), integrates W by the trapezoid rule over the
passes, and prints it beside the energy error, split by distance from the BH, and by time.

    python benchmarks/accuracy/tree_work.py [--n 1000] [--t-end 8] [--set gravity.theta=0.3 ...]
"""
import argparse
from pathlib import Path

import numpy as np

import hybrid
from hybrid.analysis.diagnostics import conserved_energy
from hybrid.gravity import self_gravity
from hybrid.gravity.direct import direct_gravity

SCENES = Path(__file__).resolve().parents[2] / "data" / "scenes"


def main():
    ap = argparse.ArgumentParser()
    ap.add_argument("--n", type=int, default=1000)
    ap.add_argument("--t-end", type=float, default=8.0)
    ap.add_argument("--set", action="append", default=[], metavar="KEY=VALUE")
    a = ap.parse_args()
    scene = hybrid.Scene.from_toml(SCENES / "thesis.toml", [
        f"star.n_particles={a.n}", f"run.t_end={a.t_end}", "output.diagnostics_dt=0.05",
        "output.snapshot_dt=1000", "output.checkpoint_dt=1000", *a.set])
    sim = hybrid.Simulation(scene)
    rows = []
    compute = self_gravity.SelfGravity.compute

    def measured(stage, gas, points=None):
        before = gas.acc.copy()
        compute(stage, gas, points)
        if points is None or points.index("bh") < 0:
            return
        da = (gas.acc - before) - direct_gravity(gas.pos, gas.mass, gas.h, stage.kid)[0]
        r = np.linalg.norm(gas.pos - points.positions()[points.index("bh")], axis=1)
        p = gas.mass * np.einsum("ij,ij->i", gas.vel, da)
        rows.append((sim.state.t, p.sum(), p[r < 1].sum(), p[(r >= 1) & (r < 3)].sum(),
                     p[r >= 3].sum()))

    self_gravity.SelfGravity.compute = measured   # this process only: a measurement
    sim.run()
    e = conserved_energy(sim.diagnostics)
    e0 = abs(e[0])
    w = np.array(sorted(rows, key=lambda x: x[0]))
    t = w[:, 0]

    def work(col, upto=np.inf):
        m = t <= upto
        return float(np.sum(0.5 * (w[m][1:, col] + w[m][:-1, col]) * np.diff(t[m]))) / e0

    print(f"{' '.join(a.set) or 'defaults'}, N = {a.n}, t = 0..{a.t_end:g}, "
          f"{sim.state.steps} steps: max - min of E {np.ptp(e) / e0:.3e} of |E0|, end "
          f"{(e[-1] - e[0]) / e0:+.3e}; work of the tree's force error {work(1):+.3e} "
          f"(gas within 1 Rsun of the BH {work(2):+.2e}, 1-3 Rsun {work(3):+.2e}, "
          f"beyond {work(4):+.2e})")
    print("by t: " + " ".join(f"{k:g}: {work(1, k):+.1e}"
                              for k in np.arange(1.0, a.t_end + 0.5, 1.0)))


if __name__ == "__main__":
    main()

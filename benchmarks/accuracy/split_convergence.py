"""Convergence of the Bridge's split (fast particles on substeps) with the step.

The hard case where the split engages most: the BH starts inside an N = 500 star (thesis
scene, periastron 1, separation 2; direct-summation self-gravity so the forces are smooth),
run to t = 1 at sph.courant C = 0.2, 0.1, 0.05 (every limit scales with C). Each run's final
BH position is compared with a reference run with one global step at C = 0.025 (its own
error ~1e-6 Rsun, from the global runs' second-order convergence), and the orders between
successive C are printed with the energy error and the split's size.

    python benchmarks/accuracy/split_convergence.py [--set key=value ...]
"""
import argparse
from pathlib import Path

import numpy as np

import hybrid

SCENE = Path(__file__).resolve().parents[2] / "data" / "scenes" / "thesis.toml"
BASE = ["star.n_particles=500", "orbit.periastron=1.0", "orbit.separation=2.0",
        "run.t_end=1.0", "output.diagnostics_dt=10", "output.snapshot_dt=1000",
        "output.checkpoint_dt=1000", "gravity.method=direct"]


def run(courant, sets):
    scene = hybrid.Scene.from_toml(SCENE, BASE + sets + [f"sph.courant={courant}"])
    sim = hybrid.Simulation(scene).run()
    d = sim.diagnostics
    de = abs(d["e_tot"][-1] - d["e_tot"][0]) / abs(d["e_tot"][0])
    return (sim.point_mass_state()["positions"][0], sim.state.steps, de,
            int(d["n_sub"].max()), int(d["n_fast"].max()))


def main():
    ap = argparse.ArgumentParser()
    ap.add_argument("--set", action="append", default=[], metavar="KEY=VALUE",
                    help="scene override for all runs (repeatable)")
    a = ap.parse_args()
    ref = run(0.025, a.set + ["timestep.subcycle=false"])[0]
    for label, sets in (("split", a.set), ("one global step", a.set + ["timestep.subcycle=false"])):
        errs = []
        for c in (0.2, 0.1, 0.05):
            x, steps, de, n_sub, n_fast = run(c, sets)
            errs.append(float(np.linalg.norm(x - ref)))
            print(f"{label:16s} C = {c:<5} {steps:5d} steps, n_sub <= {n_sub:3d}, "
                  f"n_fast <= {n_fast:2d}: |x_BH - x_ref| = {errs[-1]:.3e}, |dE/E| = {de:.2e}",
                  flush=True)
        orders = np.log2(np.array(errs[:-1]) / np.array(errs[1:]))
        print(f"{label:16s} orders {np.round(orders, 2).tolist()} "
              f"({' '.join(a.set) or 'shipped settings'})")


if __name__ == "__main__":
    main()

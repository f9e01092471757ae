"""The energy error of the thesis encounter through periastron against the step and the
gravity settings (issue 20's floor): the thesis scene at N particles to t_end, max - min of
e_tot over |e_tot(0)| (thesis Fig. 3.1's measure), steps and wall time, one line per run.

    python benchmarks/accuracy/energy_floor.py [--n 1000] [--t-end 8] [--diagnostics-dt 0.05] \
        [--set gravity.theta=0.3 --set sph.courant=0.15 ...]

Each call is one run; a study is a loop over calls (docs/log/2026-12-17-energy-floor.md).
"""
import argparse
import time
from pathlib import Path

import numpy as np

import hybrid

SCENES = Path(__file__).resolve().parents[2] / "data" / "scenes"


def main():
    ap = argparse.ArgumentParser()
    ap.add_argument("--n", type=int, default=1000)
    ap.add_argument("--t-end", type=float, default=8.0)
    ap.add_argument("--diagnostics-dt", type=float, default=0.05)
    ap.add_argument("--set", action="append", default=[], metavar="KEY=VALUE")
    a = ap.parse_args()
    scene = hybrid.Scene.from_toml(SCENES / "thesis.toml", [
        f"star.n_particles={a.n}", f"run.t_end={a.t_end}", f"output.diagnostics_dt={a.diagnostics_dt}",
        "output.snapshot_dt=1000", "output.checkpoint_dt=1000", *a.set])
    sim = hybrid.Simulation(scene)
    t0 = time.perf_counter()
    sim.run()
    e = sim.diagnostics["e_tot"]
    print(f"{' '.join(a.set) or 'defaults'}: max - min of e_tot {np.ptp(e) / abs(e[0]):.3e} "
          f"of |E0|, end {(e[-1] - e[0]) / abs(e[0]):+.3e}, {sim.state.steps} steps, "
          f"{len(e)} rows, {time.perf_counter() - t0:.1f} s (the run, without the star's set-up)")


if __name__ == "__main__":
    main()

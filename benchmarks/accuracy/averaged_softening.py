"""The energy error of StarSmasher's averaged point-mass softening against the step.

The case of tests/unit/test_point_mass.py: the BH (bh.softening = 1, as StarSmasher's hco)
inside a small unrelaxed star (thesis scene, N = 300, periastron 1, separation 2), t =
0..0.4, with gravity.point_mass_softening = "average" (or the point mass's own softening,
--softening point_mass), with one global step and with the fast/slow split, at sph.courant
0.3 / 0.15 / 0.075. Prints max |E/E0 - 1| (docs/scenes.md quotes it), the steps, and the
order between successive C (2: second order).

    python benchmarks/accuracy/averaged_softening.py [--softening average|point_mass]
        [--set key=value ...]
"""
import argparse
import math
from pathlib import Path

import numpy as np

import hybrid

SCENE = Path(__file__).resolve().parents[2] / "data" / "scenes" / "thesis.toml"
BASE = ["star.n_particles=300", "star.relax=false", "orbit.periastron=1.0",
        "orbit.separation=2.0", "bh.softening=1.0", "run.t_end=0.4",
        "output.diagnostics_dt=0.02", "output.snapshot_dt=1000", "output.checkpoint_dt=1000"]
COURANT = (0.3, 0.15, 0.075)


def energy_error(sets):
    sim = hybrid.Simulation(hybrid.Scene.from_toml(SCENE, BASE + sets)).run()
    e = sim.diagnostics["e_tot"]
    return float(np.max(np.abs(e / e[0] - 1.0))), sim.state.steps


def main():
    ap = argparse.ArgumentParser()
    ap.add_argument("--softening", default="average", choices=("average", "point_mass"))
    ap.add_argument("--set", action="append", default=[], metavar="KEY=VALUE")
    a = ap.parse_args()
    print(f"gravity.point_mass_softening = {a.softening} {' '.join(a.set)}")
    for subcycle in ("false", "true"):
        errors = []
        for c in COURANT:
            err, steps = energy_error([f"gravity.point_mass_softening={a.softening}",
                                       f"timestep.subcycle={subcycle}", f"sph.courant={c}",
                                       *a.set])
            order = "" if not errors else \
                f", order {math.log(errors[-1] / err) / math.log(2):.2f}"
            errors.append(err)
            print(f"  subcycle {subcycle:5s} C = {c:<5g}: max |dE/E| {err:.3e}, "
                  f"{steps} steps{order}", flush=True)


if __name__ == "__main__":
    main()

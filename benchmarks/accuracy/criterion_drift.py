"""The energy error of the tree's opening criteria from one state of a run: the run's
checkpoint is continued for --t t_unit once per criterion, and the energy is taken with
E_pot summed directly (hybrid.gravity.direct) at both ends, so the figure is the dynamics'
error and not that of any walk's potential. For the disrupted phase of the thesis encounter
(the t = 20 state), where the tree's force error does its work on the debris.

    python benchmarks/accuracy/criterion_drift.py RUN_DIR [--t 1] \
        [--case NAME=KEY=VALUE[;KEY=VALUE...] ...]

Default cases: "geometric theta 0.5" and "relative alpha 3e-4". Each case is the run's
resolved scene with the case's [gravity] keys: a checkpoint may not change physics keys
(Simulation.from_checkpoint), so the case's keys replace the gravity stage's parameters
after the checkpoint is read (the stage keeps no state but the relative criterion's |a| of
the last pass, which the checkpoint holds). Nothing is written to RUN_DIR.
"""
import argparse
import dataclasses
import tempfile
import time

import numpy as np

import hybrid
from hybrid.analysis.diagnostics import conserved_energy_direct

CASES = ("geometric theta 0.5=opening=geometric;theta=0.5",
         "relative alpha 3e-4=opening=relative;alpha=3e-4")


def _case(text):
    name, _, keys = text.partition("=")
    out = {}
    for item in filter(None, keys.split(";")):
        k, _, v = item.partition("=")
        out[k.removeprefix("gravity.")] = v
    return name, out


def main():
    ap = argparse.ArgumentParser()
    ap.add_argument("run_dir")
    ap.add_argument("--t", type=float, default=1.0)
    ap.add_argument("--case", action="append", default=None)
    a = ap.parse_args()
    for name, keys in map(_case, a.case or CASES):
        # the continuation's outputs go to a scratch directory, not RUN_DIR
        scratch = tempfile.TemporaryDirectory(prefix="criterion_drift_")
        sim = hybrid.Simulation.from_checkpoint(a.run_dir, ["run.t_end=1e5"],
                                                out=scratch.name)
        p = sim.gravity.p
        typed = {k: type(getattr(p, k))(v) for k, v in keys.items()}
        sim.gravity.p = dataclasses.replace(p, **typed)
        t0, steps0 = sim.t, sim.state.steps
        e0 = conserved_energy_direct(sim)
        w0 = time.perf_counter()
        sim.run(t0 + a.t)
        wall = time.perf_counter() - w0
        e1 = conserved_energy_direct(sim)
        print(f"{name}: t = {t0:g}..{sim.t:g}, N = {sim.gas.n}, conserved E change with E_pot direct "
              f"{(e1 - e0) / abs(e0):+.3e} of |E|, {sim.state.steps - steps0} steps, "
              f"{wall:.1f} s")
        scratch.cleanup()


if __name__ == "__main__":
    main()

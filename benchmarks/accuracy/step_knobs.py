"""What the step's knobs do to the energy error from one state: continue a copy of a run
from its checkpoint for --t t_unit with [timestep] keys changed (which `hybrid resume`
refuses, since they change the run), and print the conserved energy's least-squares slope,
its change and its max - min over the stretch (E = e_tot + e_acc_cum - e_fb_cum, E_unit),
the steps and the wall time. The run directory itself is not touched.

    python benchmarks/accuracy/step_knobs.py RUN_DIR [--t 10]
        [--case NAME=KEY=VALUE[;KEY=VALUE...] ...] [--keep DIR]

--keep DIR keeps each continued run as DIR/NAME (its diagnostics, to look at where the
energy moved); without it they are thrown away.

KEY is a field of the [timestep] section (hybrid.scene.TimestepParams), e.g.
subcycle=false (one global step), substep_factor=0.1. Default cases: the run's own
settings, one global step, substep_factor 0.1 and 0.03.
"""
import argparse
import dataclasses
import shutil
import tempfile
import time
from pathlib import Path

import numpy as np

import hybrid
from hybrid.io.diagnostics import read_diagnostics

DEFAULT_CASES = ("as run=", "global=subcycle=false", "substep 0.1=substep_factor=0.1",
                 "substep 0.03=substep_factor=0.03")


def _case(text):
    name, _, sets = text.partition("=")
    return name, dict(s.split("=", 1) for s in sets.split(";") if s)


def _value(old, text):
    if isinstance(old, bool):
        return text.strip().lower() == "true"
    return type(old)(text)


def main():
    ap = argparse.ArgumentParser()
    ap.add_argument("run_dir")
    ap.add_argument("--t", type=float, default=10.0)
    ap.add_argument("--case", action="append", default=None)
    ap.add_argument("--keep", default=None, help="keep each continued run as KEEP/NAME")
    a = ap.parse_args()
    src = Path(a.run_dir)
    print(f"from {src}, {a.t:g} t_unit (E_unit):")
    print(f"{'case':14s} {'slope':>11s} {'change':>11s} {'max - min':>10s} {'steps':>7s} "
          f"{'wall s':>7s}")
    for name, sets in map(_case, a.case or DEFAULT_CASES):
        with tempfile.TemporaryDirectory() as tmp:
            run = Path(tmp) / "run"
            shutil.copytree(src, run)
            t_ck = float(read_diagnostics(run / "diagnostics.csv")["t"][-1])
            sim = hybrid.Simulation.from_checkpoint(run, [f"run.t_end={t_ck + a.t:.17g}"])
            p = sim.bridge.p
            sim.bridge.p = dataclasses.replace(
                p, **{k: _value(getattr(p, k), v) for k, v in sets.items()})
            t0, steps0 = sim.t, sim.state.steps
            wall = time.perf_counter()
            sim.run()
            wall = time.perf_counter() - wall
            d = read_diagnostics(run / "diagnostics.csv")
            m = d["t"] >= t0 - 1e-9
            e = (d["e_tot"] + d["e_acc_cum"] - d["e_fb_cum"])[m]
            t = d["t"][m]
            print(f"{name:14s} {np.polyfit(t, e, 1)[0]:+11.2e} {e[-1] - e[0]:+11.2e} "
                  f"{np.ptp(e):10.2e} {sim.state.steps - steps0:7d} {wall:7.0f}", flush=True)
            if a.keep:
                dest = Path(a.keep) / name.replace(" ", "_")
                dest.parent.mkdir(parents=True, exist_ok=True)
                shutil.copytree(run, dest)


if __name__ == "__main__":
    main()

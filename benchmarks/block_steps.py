"""What the Bridge's levels of substeps (timestep.levels, hybrid.bridge: individual
power-of-two substeps for the fast gas) buy on a state of a run: its checkpoint is continued
for --t t_unit once per number of levels, and each continuation reports its wall time per
t_unit, its steps, substeps and fast particles, the fast particles' updates per t_unit
(each on its own level's substeps; the step's planned length), and its energy error: the
change of the conserved energy (e_tot + e_acc_cum - e_fb_cum) with E_pot summed directly at
both ends (hybrid.gravity.direct, so that no walk's potential error enters), and max - min
of the diagnostics' conserved energy over the stretch, both over |E| at the start.

    python benchmarks/block_steps.py RUN_DIR [--t 10] [--levels 1,4,8] [--fraction F]
        [--fast-cost C]
    python benchmarks/block_steps.py RUN_DIR --ideal

A checkpoint may not change physics keys (Simulation.from_checkpoint), so each case's
timestep.levels (and --fraction's timestep.subcycle_fraction) replaces the Bridge's
parameter after the checkpoint is read (the split
then chosen at the first step's end uses it; the first step runs with the checkpoint's).
One step is taken before the clock starts, so that compiling is not timed. Nothing is
written to RUN_DIR.
"""
import argparse
import dataclasses
import statistics
import tempfile
import time

import numba
import numpy as np

import hybrid
import hybrid.bridge
from hybrid.analysis.diagnostics import conserved_energy, conserved_energy_direct


def continue_with(run_dir: str, levels: int, t: float, **timestep) -> dict:
    scratch = tempfile.TemporaryDirectory(prefix="block_steps_")
    sim = hybrid.Simulation.from_checkpoint(run_dir, ["run.t_end=1e5",
                                                      "output.snapshot_dt=1e4",
                                                      "output.checkpoint_dt=1e4"],
                                            out=scratch.name)
    sim.bridge.p = dataclasses.replace(sim.bridge.p, levels=levels, **timestep)
    sim.step()   # compiles / loads every kernel; the split it ends with has the levels
    subs, fast = [], []
    t0, steps0, e0 = sim.t, sim.state.steps, conserved_energy_direct(sim)
    rows0 = len(sim.diagnostics["t"])
    w0 = time.perf_counter()
    updates = 0.0   # the fast particles' updates on substeps (each level's own)
    while sim.t < t0 + t * (1 - 1e-12):
        sp = sim.bridge.state
        fast.append(int(np.count_nonzero(sp.level)))
        big_l = sp.n_levels
        k, strides = hybrid.bridge.Bridge.substep_plan(sp.dt_next, sp.dt_sub_next, big_l)
        counts = np.bincount(sp.level, minlength=big_l + 1)[1:]
        updates += float((counts * k / np.array(strides)).sum())
        sim.step()
        subs.append(sim.state.n_sub)
    wall = time.perf_counter() - w0
    sim.close()
    e1 = conserved_energy_direct(sim)
    d = sim.diagnostics
    ec = np.asarray(conserved_energy({k: v[rows0:] for k, v in d.items()}))
    out = dict(levels=levels, t0=t0, t1=sim.t, n=sim.gas.n, wall=wall,
               s_per_t=wall / (sim.t - t0), steps=sim.state.steps - steps0,
               de_direct=(e1 - e0) / abs(e0), de_range=float(ec.max() - ec.min()) / abs(e0),
               substeps=statistics.median(subs), fast=statistics.median(fast),
               updates=updates / (sim.t - t0))
    scratch.cleanup()
    return out


def ideal(run_dir: str) -> None:
    """The ceiling of individual timesteps at the checkpoint's state: each particle's limit
    as the split sees it (hybrid.bridge.Bridge.split: its SPH limits and the proximity
    limits, the latter x timestep.substep_factor for the limit of a substep), and the
    particle updates per t_unit if every particle were updated only on the longest
    power-of-two fraction of a top step within its limit (a perfect block scheme whose
    update costs what a particle of a full pass costs), against what the split does now:
    N full-pass updates per step and the fast particles' updates on every substep."""
    scratch = tempfile.TemporaryDirectory(prefix="block_steps_")
    sim = hybrid.Simulation.from_checkpoint(run_dir, ["run.t_end=1e5",
                                                      "output.snapshot_dt=1e4",
                                                      "output.checkpoint_dt=1e4"],
                                            out=scratch.name)
    sim.step()
    gas, br, pts = sim.gas, sim.bridge, sim.points
    p = br.p
    sph = br.hydro.particle_timesteps(gas, gas.acc + br.coupling.acc)
    for stage in br.limiters:
        limit = stage.timesteps(gas, pts)
        if limit is not None:
            np.minimum(sph, limit, out=sph)
    prox = br.coupling.proximity_timesteps(gas, pts) * br.hydro.p.courant * p.proximity_factor
    step_limit = np.minimum(sph, prox)
    sub_limit = np.minimum(sph, p.substep_factor * prox)
    sp = br.state
    k, _ = br.substeps(sp.dt_next)
    n_fast = int(np.count_nonzero(sp.level))
    print(f"{run_dir}: t = {sim.t:.4g}, N = {gas.n}; the split: step {sp.dt_next:.3g}, "
          f"{k} substeps, {n_fast} fast: {gas.n / sp.dt_next:.3g} full-pass updates and "
          f"{n_fast * k / sp.dt_next:.3g} fast-particle substep updates per t_unit")
    q = (0.01, 0.05, 0.1, 0.5)
    print("  limits, quantiles " + " / ".join(f"{x:g}" for x in q) + ": step "
          + " / ".join(f"{np.quantile(step_limit, x):.3g}" for x in q) + ", substep "
          + " / ".join(f"{np.quantile(sub_limit, x):.3g}" for x in q))
    for name, lim in (("step limits", step_limit), ("substep limits", sub_limit)):
        for top in (0.25, 1.0):
            level = np.ceil(np.log2(np.maximum(top / np.minimum(lim, top), 1.0)))
            print(f"  ideal block steps on the {name}, top step {top:g}: "
                  f"{(2.0 ** level).sum() / top:.3g} updates per t_unit, "
                  f"{int(level.max()) + 1} levels")
    scratch.cleanup()


def main():
    ap = argparse.ArgumentParser()
    ap.add_argument("run_dir")
    ap.add_argument("--t", type=float, default=10.0)
    ap.add_argument("--levels", default="1,4,8")
    ap.add_argument("--fast-cost", type=float, default=None,
                    help="hybrid.bridge.FAST_COST for every case (the split's estimate of a "
                         "fast particle's substep in full-pass updates; default: the code's)")
    ap.add_argument("--ideal", action="store_true",
                    help="print the ceiling of individual timesteps at the state instead")
    ap.add_argument("--fraction", type=float, default=None,
                    help="timestep.subcycle_fraction for every case (default: the run's)")
    a = ap.parse_args()
    extra = {} if a.fraction is None else {"subcycle_fraction": a.fraction}
    if a.fast_cost is not None:
        hybrid.bridge.FAST_COST = a.fast_cost
    if a.ideal:
        ideal(a.run_dir)
        return
    print(f"{a.run_dir}: {numba.get_num_threads()} threads")
    for lv in (int(x) for x in a.levels.split(",")):
        r = continue_with(a.run_dir, lv, a.t, **extra)
        print(f"levels {r['levels']}: t = {r['t0']:.4g}..{r['t1']:.4g}, N = {r['n']}, "
              f"{r['wall']:.1f} s ({r['s_per_t']:.3g} s per t_unit), {r['steps']} steps, "
              f"median {r['substeps']:g} finest substeps and {r['fast']:g} fast per step, "
              f"{r['updates']:.3g} fast-particle updates per t_unit; "
              f"conserved E change (E_pot direct) {r['de_direct']:+.2e}, "
              f"max - min {r['de_range']:.2e} of |E|")


if __name__ == "__main__":
    main()

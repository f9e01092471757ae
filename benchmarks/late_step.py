"""Where a step goes in any state of a run: continues a run from its checkpoint (e.g. the
late phase of the thesis encounter, after the disruption, where a few particles orbiting
the BH take the coupling's substeps) for --steps steps and times each part of the step:

* slow forces: the full force evaluation that closes the step (density, hydro forces,
  self-gravity, feedback);
* substeps: the coupling substeps' fast part (the fast particles' density, hydro pairs
  and near-field self-gravity, hybrid.bridge.Bridge.substep), and their coupling forces
  (gas <-> point masses for all the gas) and kicks, drifts and REBOUND;
* split: choosing the next step and its fast particles (Bridge.split, Bridge.close);
* accrete: the sink (and the coupling forces again after a swallow);
* rest: the sort and the bookkeeping.

    python benchmarks/late_step.py RUN_DIR [--steps 20] [--levels L] [--set KEY=VALUE ...]

--set changes a field of the [timestep] section for the continuation (e.g.
substep_factor=0.01); --levels L is --set levels=L.

Nothing is written to RUN_DIR (the continuation writes into a scratch directory). Medians
over the steps; the substeps per step and the fast particles are the run's own.
"""
import argparse
import dataclasses
import statistics
import tempfile
import time

import numba

import hybrid


def _value(old, text):
    if isinstance(old, bool):
        return text.strip().lower() == "true"
    return type(old)(text)


def main():
    ap = argparse.ArgumentParser()
    ap.add_argument("run_dir")
    ap.add_argument("--steps", type=int, default=20)
    ap.add_argument("--levels", type=int, default=None,
                    help="timestep.levels for the continuation (default: the run's)")
    ap.add_argument("--set", action="append", default=[], metavar="KEY=VALUE",
                    help="a [timestep] field for the continuation (default: the run's)")
    a = ap.parse_args()
    scratch = tempfile.TemporaryDirectory(prefix="late_step_")
    sim = hybrid.Simulation.from_checkpoint(
        a.run_dir, ["run.t_end=1e5", "output.diagnostics_dt=1e4", "output.snapshot_dt=1e4",
                    "output.checkpoint_dt=1e4"], out=scratch.name)
    sets = dict(s.split("=", 1) for s in a.set)
    if a.levels is not None:
        sets["levels"] = str(a.levels)
    if sets:
        # physics keys: a checkpoint may not change them, so the Bridge's copy is replaced
        # (the split chosen at the first step's end uses it)
        p = sim.bridge.p
        sim.bridge.p = dataclasses.replace(p, **{k: _value(getattr(p, k), v)
                                                 for k, v in sets.items()})
    sim.step()   # compiles / loads every kernel
    timings = {}
    inside = [0.0]   # time of the timed calls made within the current one

    def timed(name, fn):
        """fn, its own time (less that of timed calls within it) added to timings[name]."""
        def inner(*args, **kw):
            outer, inside[0] = inside[0], 0.0
            t0 = time.perf_counter()
            out = fn(*args, **kw)
            dt = time.perf_counter() - t0
            timings[name] = timings.get(name, 0.0) + dt - inside[0]
            inside[0] = outer + dt
            return out
        return inner

    br = sim.bridge
    # instance attributes shadow the methods: the step calls these wrappers
    sim._slow_forces = timed("slow forces", sim._slow_forces)
    sim._fast_forces = timed("coupling forces", sim._fast_forces)
    sim._accrete = timed("accrete", sim._accrete)
    br.substep = timed("substep pairs", br.substep)
    br.split = timed("split", br.split)
    br.close = timed("split", br.close)
    parts = ("slow forces", "substep pairs", "coupling forces", "split", "accrete")
    rows = {k: [] for k in parts + ("rest", "step")}
    subs, fast = [], []
    for _ in range(a.steps):
        timings.clear()
        n_fast = int(br.state.fast.sum())
        t0 = time.perf_counter()
        sim.step()
        total = time.perf_counter() - t0
        for k in parts:
            rows[k].append(timings.get(k, 0.0))
        rows["rest"].append(total - sum(timings.get(k, 0.0) for k in parts))
        rows["step"].append(total)
        subs.append(sim.state.n_sub)
        fast.append(n_fast)
    print(f"{a.run_dir}: t = {sim.t:.4g}, N = {sim.gas.n}, {numba.get_num_threads()} threads, "
          f"median of {a.steps} steps; {statistics.median(subs):g} substeps per step, "
          f"{statistics.median(fast):g} fast particles, dt = {sim.state.dt:.3g}")
    for k, v in rows.items():
        print(f"  {k:16s} {statistics.median(v) * 1e3:8.2f} ms")
    scratch.cleanup()


if __name__ == "__main__":
    main()

"""What the sink costs a run: the share of wall time spent between steps swallowing gas and
evaluating every force again for the gas that is left (hybrid.driver.Simulation._accrete).

    python benchmarks/sink_cost.py [--scene data/scenes/thesis_sink.toml] [--n 10000]
        [--t-end 60] [--bins 0,10,20,40,60] [--set KEY=VALUE ...]
    python benchmarks/sink_cost.py --from RUN_DIR --t-end T [--bins ...] [--full]
        [--profile K]

Runs the scene in memory (no output files), or continues RUN_DIR's checkpoint to T (its
outputs into a scratch folder), and prints, per stretch of t: the steps, the steps that
swallowed, the particles swallowed, the wall time of the stretch and the share of it spent
in the swallows and the force update after them. ``--full``: evaluate every force again
after each swallow (the driver's fallback) instead of the local update (Simulation.
_forces_without), to compare the two on the same stretch. ``--profile K``: a cProfile of
the swallowing calls alone (the swallow, the ledger and the force update after it), its K
functions of most own time, to see where a swallow's time goes.
"""
from __future__ import annotations

import argparse
import cProfile
import io
import pstats
import tempfile
import time
from pathlib import Path

import numpy as np

import hybrid

ROOT = Path(__file__).resolve().parents[1]


def main():
    ap = argparse.ArgumentParser(description=__doc__.split("\n\n")[0])
    ap.add_argument("--scene", default=str(ROOT / "data" / "scenes" / "thesis_sink.toml"))
    ap.add_argument("--n", type=int, default=10000)
    ap.add_argument("--t-end", type=float, default=60.0)
    ap.add_argument("--bins", default="0,10,20,40,60")
    ap.add_argument("--set", action="append", default=[], metavar="KEY=VALUE")
    ap.add_argument("--from", dest="run_dir", metavar="RUN_DIR",
                    help="continue this run's checkpoint instead of starting the scene")
    ap.add_argument("--full", action="store_true",
                    help="a full force evaluation after each swallow (the fallback)")
    ap.add_argument("--profile", type=int, default=0, metavar="K",
                    help="print the K functions of most own time in the swallowing calls")
    a = ap.parse_args()
    if a.run_dir:
        scratch = Path(tempfile.mkdtemp(prefix="sink_cost-"))
        sim = hybrid.Simulation.from_checkpoint(a.run_dir, [f"run.t_end={a.t_end}"],
                                                out=scratch)
        what = f"{a.run_dir} from t = {sim.state.t:g}"
    else:
        scene = hybrid.Scene.from_toml(a.scene, [f"star.n_particles={a.n}",
                                                 f"run.t_end={a.t_end}", *a.set])
        sim = hybrid.Simulation(scene, None)
        what = f"{a.scene}, N = {a.n}, t = 0"
    if a.full:
        sim.stages.sink.LOCAL_REMOVAL = False
    log = []   # (t at the call, seconds, particles swallowed) per swallowing call
    accrete = sim._accrete
    prof = cProfile.Profile() if a.profile else None

    def timed(dt):
        n0, t0 = sim.state.n_acc, time.perf_counter()
        if prof is not None:
            prof.enable()
        took = accrete(dt)
        if prof is not None:
            prof.disable()
        if took:
            log.append((sim.state.t, time.perf_counter() - t0, sim.state.n_acc - n0))
        return took

    sim._accrete = timed
    steps = []   # (t after the step, wall clock after the step)
    step = sim._step

    def counted(*args, **kw):
        step(*args, **kw)
        steps.append((args[1], time.perf_counter()))

    sim._step = counted
    t_start = time.perf_counter()
    sim.run()
    bins = [float(x) for x in a.bins.split(",")]
    t_steps = np.array([s[0] for s in steps])
    clock = np.array([s[1] for s in steps])
    acc = np.array(log) if log else np.zeros((0, 3))
    print(f"{what}..{a.t_end:g} ({'full evaluation' if a.full else 'local update'} after "
          f"a swallow): {len(steps)} steps, {acc.shape[0]} swallowing, "
          f"{int(acc[:, 2].sum())} particles swallowed, {clock[-1] - t_start:.1f} s, "
          f"{1e3 * acc[:, 1].mean() if acc.size else 0.0:.1f} ms per swallow")
    print("| t | steps | swallowing steps | particles | wall s | share in swallows |")
    print("|---|---|---|---|---|---|")
    for lo, hi in zip(bins[:-1], bins[1:]):
        sel = (t_steps > lo) & (t_steps <= hi)
        if not sel.any():
            continue
        k = np.flatnonzero(sel)
        wall = clock[k[-1]] - (clock[k[0] - 1] if k[0] > 0 else t_start)
        # a swallow at the start of a step belongs to the step that follows it
        s = (acc[:, 0] >= lo) & (acc[:, 0] < hi)
        print(f"| {lo:g}-{hi:g} | {int(sel.sum())} | {int(s.sum())} | {int(acc[s, 2].sum())} "
              f"| {wall:.1f} | {acc[s, 1].sum() / wall:.3f} |")
    if prof is not None and acc.size:
        out = io.StringIO()
        stats = pstats.Stats(prof, stream=out)
        print(f"\nthe swallowing calls' own time, per swallow (ms), {acc.shape[0]} calls:")
        rows = sorted(stats.stats.items(), key=lambda kv: -kv[1][2])[:a.profile]
        for (file, line, fn), (cc, nc, tt, ct, _) in rows:
            print(f"  {1e3 * tt / acc.shape[0]:7.2f} own {1e3 * ct / acc.shape[0]:7.2f} "
                  f"cumulative {nc / acc.shape[0]:6.1f} calls  {Path(file).name}:{line} {fn}")


if __name__ == "__main__":
    main()

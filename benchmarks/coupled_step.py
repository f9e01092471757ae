"""Cost of one coupled step (issue 5): the thesis encounter (15 Msun BH + 8 Msun SPH star,
ideal gas + radiation, tree self-gravity) at N particles, timed per stage over a run of
steps starting at t = 0 (BH 10 Rsun away). The star is placed but not relaxed (relaxation
does not change the cost of a step), against StarSmasher's CPU build measured on this
machine (2 MPI ranks, direct gravity, with the BH; STARSMASHER below, each figure with where
it is from): the measurement nearest in N is printed with the ratio. Target (issue 20):
<= 1/10 of StarSmasher with its own SPH settings (cubic spline, 40 neighbours), and
<= 0.15 s/step at N = 2e4 with the shipped Wendland C4 / 128.

    python benchmarks/coupled_step.py [--n 20000] [--steps 20] [--set key=value ...]
        [--starsmasher S_PER_STEP]   (your own StarSmasher figure at this N instead)
    python benchmarks/coupled_step.py --ns 1000,3000,10000,30000,100000,200000 [--steps 10]
        (each N in its own process, one after another; the table of s/step and the
        least-squares exponent of s/step against N)

``--set`` overrides scene keys, e.g. StarSmasher's own SPH settings for a like-for-like
comparison (its defaults: cubic spline, nnopt = 23, "almost 40 neighbours"):
``--set sph.kernel=cubic_spline --set sph.n_neighbours=40``.
"""
import argparse
import statistics
import time
from pathlib import Path

import numba

import hybrid

SCENES = Path(__file__).resolve().parents[1] / "data" / "scenes"
# StarSmasher's CPU build on this machine, 2 MPI ranks, direct gravity, with the BH:
# N (gas particles; StarSmasher's run has the BH as one more) -> (s per step, where the
# figure is from). The host's speed varies between days and
# between machines (issue 20's 0.874 s at N = 19938, 2026-12-14's 0.66 s), so the figures
# are the ones measured side by side with hybrid in one sitting, hybrid's steps interleaved
# with StarSmasher's runs: Blackollider's CPU build (jalombar/starsmasher, gfortran 12 -O3
# -march=native -fallow-argument-mismatch, Open MPI 4.1), the TWIN star relaxed at
# n = 20000 / 3000, then the encounter (iname 'hyp', mbh 15, sep0 10, bimpact 3.9), median
# of its own "mainit" per-iteration time (docs/performance.md)
STARSMASHER = {
    2988: (0.026, "2026-12-24, side by side with hybrid, 3 runs of 37 iterations"),
    19938: (0.676, "2026-12-24, side by side with hybrid, 3 runs of 22 iterations; "
                   "0.672-0.682"),
}


def main():
    ap = argparse.ArgumentParser()
    ap.add_argument("--n", type=int, default=20000)
    ap.add_argument("--steps", type=int, default=20)
    ap.add_argument("--set", action="append", default=[], metavar="KEY=VALUE",
                    help="scene override (repeatable)")
    ap.add_argument("--starsmasher", type=float, metavar="S_PER_STEP",
                    help="StarSmasher's s/step at this N, measured by you, to compare with")
    ap.add_argument("--ns", help="comma-separated N: the cost's scaling with N")
    a = ap.parse_args()
    if a.ns:
        return scaling([int(x) for x in a.ns.split(",")], a.steps, a.set)
    scene = hybrid.Scene.from_toml(SCENES / "thesis.toml", [
        f"star.n_particles={a.n}", "star.relax=false", "run.t_end=1000",
        "output.diagnostics_dt=1000", "output.snapshot_dt=1000", "output.checkpoint_dt=1000",
        *a.set])
    sim = hybrid.Simulation(scene)
    sim.step()  # compiles / loads every kernel, first forces
    stages = {"density": [], "hydro forces": [], "self-gravity": [], "coupling": [],
              "accretion": [], "rest": [], "step": []}
    hydro, grav, coup = sim.hydro, sim.gravity, sim.coupling
    # wrap the stage calls to time them without changing what the step does
    from hybrid.sph import hydro as hmod
    timings = {}

    def timed(name, fn):
        def inner(*args, **kw):
            t0 = time.perf_counter()
            out = fn(*args, **kw)
            timings[name] = timings.get(name, 0.0) + time.perf_counter() - t0
            return out
        return inner

    hmod.compute_density = timed("density", hmod.compute_density)
    hmod.hydro_forces = timed("hydro forces", hmod.hydro_forces)
    grav.compute = timed("self-gravity", grav.compute)
    coup.compute = timed("coupling", coup.compute)
    acc = sim.stages.accretion   # with --set accretion.model=...: the feedback pass
    if acc is not None:
        acc.compute = timed("accretion", acc.compute)
    for _ in range(a.steps):
        timings.clear()
        t0 = time.perf_counter()
        sim.step()
        total = time.perf_counter() - t0
        for k in ("density", "hydro forces", "self-gravity", "coupling", "accretion"):
            stages[k].append(timings.get(k, 0.0))
        stages["rest"].append(total - sum(timings.values()))
        stages["step"].append(total)
    print(f"coupled step, thesis scene, N = {sim.gas.n}, {numba.get_num_threads()} threads, "
          f"{scene.sph.kernel} with {scene.sph.n_neighbours} neighbours, median of {a.steps} "
          "steps:")
    for k, v in stages.items():
        if k == "accretion" and acc is None:
            continue
        print(f"  {k:13s} {statistics.median(v) * 1e3:8.2f} ms")
    if acc is not None:
        share = statistics.median(a / s for a, s in zip(stages["accretion"], stages["step"]))
        print(f"  the feedback pass ({acc.name}): {100 * share:.2f}% of a step (median)")
    med = statistics.median(stages["step"])
    if a.starsmasher is not None:
        n_ref, ref, src = a.n, a.starsmasher, "--starsmasher"
    else:
        n_ref = min(STARSMASHER, key=lambda n: (abs(n - a.n), -n))
        ref, src = STARSMASHER[n_ref]
    print(f"  {med:.4f} s/step; StarSmasher CPU (2 ranks) {ref} s/step at N = {n_ref} "
          f"({src}) -> ratio {med / ref:.3f}"
          + ("" if n_ref == a.n else f" (N differs: {a.n} here)"))

def scaling(ns, steps, sets):
    """Run this script at each N in a fresh process and fit s/step = c N^k."""
    import re
    import subprocess
    import sys

    import numpy as np

    rows = []
    for n in ns:
        cmd = [sys.executable, __file__, "--n", str(n), "--steps", str(steps)]
        for kv in sets:
            cmd += ["--set", kv]
        out = subprocess.run(cmd, capture_output=True, text=True, check=True).stdout
        stage = dict(re.findall(r"^  (density|hydro forces|self-gravity|step) +([0-9.]+) ms",
                                out, re.M))
        rows.append((n, {k: float(v) / 1e3 for k, v in stage.items()}))
        print(f"N = {n:7d}: {rows[-1][1]['step']:.4f} s/step (density "
              f"{rows[-1][1]['density']:.4f}, hydro forces {rows[-1][1]['hydro forces']:.4f}, "
              f"self-gravity {rows[-1][1]['self-gravity']:.4f})", flush=True)
    n = np.array([r[0] for r in rows], float)
    for k in ("step", "density", "hydro forces", "self-gravity"):
        y = np.array([r[1][k] for r in rows])
        slope = np.polyfit(np.log(n), np.log(y), 1)[0]
        print(f"  {k:13s} exponent {slope:.3f} over N = {ns[0]}..{ns[-1]}")


if __name__ == "__main__":
    main()

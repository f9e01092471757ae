"""What a fast particle's substep costs against a particle of the full pass, at a state of a
run (hybrid.bridge's FAST_COST and LEVEL_CALL_COST estimate these): the checkpoint is
continued for two steps, then the three parts of a substep's evaluation are timed for the
first 1, 10 and all of the split's fast particles: their density (summed again at their
current h), their hydro pairs (both sides) and their switched near-field self-gravity; and
the full force pass (density, hydro, self-gravity) once per particle.

    python benchmarks/subset_cost.py RUN_DIR [--repeats 20]

The 1-member figures are the part of an evaluation that does not scale with its members
(per-particle terms of all the gas, tree bounds, work arrays): LEVEL_CALL_COST N in
full-pass updates. The slope to all members is FAST_COST. Medians of --repeats. Nothing is
written to RUN_DIR.
"""
import argparse
import tempfile
import time
from types import SimpleNamespace

import numba
import numpy as np

import hybrid
from hybrid.gravity.near import subset_near_gravity
from hybrid.sph.density import compute_density


def _median_time(fn, repeats):
    fn()
    ts = []
    for _ in range(repeats):
        t0 = time.perf_counter()
        fn()
        ts.append(time.perf_counter() - t0)
    return float(np.median(ts))


def main():
    ap = argparse.ArgumentParser()
    ap.add_argument("run_dir")
    ap.add_argument("--repeats", type=int, default=20)
    a = ap.parse_args()
    scratch = tempfile.TemporaryDirectory(prefix="subset_cost_")
    sim = hybrid.Simulation.from_checkpoint(a.run_dir, ["run.t_end=1e5",
                                                        "output.snapshot_dt=1e4",
                                                        "output.checkpoint_dt=1e4"],
                                            out=scratch.name)
    sim.step()
    sim.step()
    g, hy, br = sim.gas, sim.hydro, sim.bridge
    members = br.state.members
    if not members.size:
        raise SystemExit(f"{a.run_dir}: no fast particles at t = {sim.t:.4g}")
    p = hy.p

    def density(idx):
        active = np.zeros(g.n, np.bool_)
        active[idx] = True
        compute_density(g.pos, g.mass, g.h, kid=hy.kid, n_ngb=p.n_neighbours,
                        hfloor=p.hfloor, hceiling=p.hceiling, law=p.h_law, box=hy.box,
                        vel=g.vel, zeta=g.zeta if sim.gravity is not None else None,
                        tree=hy.tree, active=active, out=(g.rho, g.omega, g.divv, g.curlv))

    def hydro(idx):
        acc, du = np.empty_like(g.acc), np.empty(g.n)
        hy.subset(g, sim.points, SimpleNamespace(members=idx, exclude=None, update=None),
                  acc, du, update=False)

    def near(idx):
        subset_near_gravity(hy.tree, idx, br.state.r_switch, g.pos, g.mass, g.h, hy.kid,
                            np.zeros_like(g.acc))

    def full():
        for stage in sim.stages.slow:
            stage.compute(g, sim.points)

    per_particle = _median_time(full, a.repeats) / g.n
    print(f"{a.run_dir}: t = {sim.t:.4g}, N = {g.n}, {members.size} fast, "
          f"{numba.get_num_threads()} threads; full pass {per_particle * 1e6:.1f} us per "
          f"particle")
    parts = (("density", density), ("hydro pairs", hydro), ("near gravity", near))
    sizes = sorted({1, min(10, members.size), members.size})
    total = {k: 0.0 for k in sizes}
    for name, fn in parts:
        row = []
        for k in sizes:
            t = _median_time(lambda: fn(members[:k]), a.repeats)
            total[k] += t
            row.append(f"{k} fast {t * 1e3:.3f} ms")
        print(f"  {name:13s} " + ", ".join(row))
    lo, hi = sizes[0], sizes[-1]
    fixed = total[lo] / per_particle
    print(f"  one evaluation with {lo} fast: {total[lo] * 1e3:.3f} ms = {fixed:.3g} full-pass "
          f"updates ({fixed / g.n:.3g} N)")
    if hi > lo:
        slope = (total[hi] - total[lo]) / (hi - lo) / per_particle
        print(f"  each further fast particle: {slope:.3g} full-pass updates")
    scratch.cleanup()


if __name__ == "__main__":
    main()

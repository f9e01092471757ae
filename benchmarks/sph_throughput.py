"""SPH throughput: particle updates (density + forces) per core-second, time per stage.

Workload (issue 3): the Sedov blast of data/scenes/sedov.toml (46^3 = 97336 particles), after
a few steps so the state is not the initial lattice. Defaults to the cubic M4 kernel with 58
neighbours, the set-up of Phantom's Sedov figure quoted in the issue; ``--kernel`` and
``--ngb`` select others (the shipped default is Wendland C4 with 128).

    python benchmarks/sph_throughput.py [--res 46] [--kernel cubic_spline] [--ngb 58]
                                        [--repeats 5] [--steps 3] [--walk]
"""
import argparse
import statistics
import time
from pathlib import Path

import numba
import numpy as np

import hybrid
from hybrid.sph.density import compute_density
from hybrid.sph.forces import hydro_forces
from hybrid.tree import build_tree, neighbour_lists

SCENES = Path(__file__).resolve().parent.parent / "data" / "scenes"


def main():
    ap = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    ap.add_argument("--res", type=int, default=46)
    ap.add_argument("--kernel", default="cubic_spline")
    ap.add_argument("--ngb", type=int, default=58)
    ap.add_argument("--repeats", type=int, default=5)
    ap.add_argument("--steps", type=int, default=3)
    ap.add_argument("--walk", action="store_true",
                    help="force pass by tree walk, not from the density pass's pair lists")
    a = ap.parse_args()
    scene = hybrid.Scene.from_toml(SCENES / "sedov.toml",
                                   [f"initial.resolution={a.res}", f"sph.kernel={a.kernel!r}",
                                    f"sph.n_neighbours={a.ngb}"])
    sim = hybrid.Simulation(scene)
    for _ in range(a.steps):  # compiles, and moves the state off the initial lattice
        sim.step()
    g, hy = sim.gas, sim.hydro
    # the pair lists the run's force pass takes from the density pass (Hydro.compute);
    # --walk times the tree-walk force pass instead
    lists = None if a.walk else hy.list_arrays(g.n)
    stages = {k: [] for k in ("tree", "density", "forces")}
    for _ in range(a.repeats):
        t = time.perf_counter()
        tree = build_tree(g.pos)
        stages["tree"].append(time.perf_counter() - t)
        t = time.perf_counter()
        compute_density(g.pos, g.mass, g.h, kid=hy.kid, n_ngb=a.ngb, box=hy.box, tree=tree,
                        vel=g.vel, lists=lists)
        stages["density"].append(time.perf_counter() - t)
        t = time.perf_counter()
        hydro_forces(tree, g.pos, g.vel, g.mass, g.h, g.rho, g.omega, g.pressure, g.cs,
                     g.divv, g.curlv, hy.box, hy.kid, 1.0, 2.0, True, 0, g.acc, g.du,
                     hy.vsig, lists=lists, work=None if lists is None else hy.list_work)
        stages["forces"].append(time.perf_counter() - t)
    med = {k: statistics.median(v) for k, v in stages.items()}
    total = sum(med.values())
    threads = numba.get_num_threads()
    off, _ = neighbour_lists(tree, g.pos, 2.0 * g.h, hy.box)
    print(f"force pass: {'tree walk' if lists is None else 'pair lists'}")
    print(f"Sedov N = {g.n}, kernel {a.kernel}, target neighbours {a.ngb} "
          f"(mean within 2h: {np.diff(off).mean():.1f}), threads = {threads}")
    for k, v in med.items():
        print(f"  {k:8s} {v * 1e3:8.2f} ms (median of {a.repeats})")
    print(f"  total    {total * 1e3:8.2f} ms -> {g.n / total:.3e} updates/s, "
          f"{g.n / total / threads:.3e} updates per core-second")


if __name__ == "__main__":
    main()

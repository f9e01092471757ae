"""SPH throughput: particle updates (density + forces) per core-second, time per stage.

Workload: the Sod tube (data/scenes/sod.toml) at a chosen resolution, 128 neighbours,
Wendland C4. Sedov (the issue's workload) arrives with the Sedov set-up. Takes ~1 minute.

    python benchmarks/sph_throughput.py [resolution] [repeats]
"""
import os
import statistics
import sys
import time

import numba
import numpy as np

import hybrid
from hybrid.sph.density import compute_density
from hybrid.sph.forces import hydro_forces, velocity_derivatives
from hybrid.sph.neighbours import neighbour_lists
from hybrid.sph.tree import build_tree


def main():
    res = int(sys.argv[1]) if len(sys.argv) > 1 else 128
    repeats = int(sys.argv[2]) if len(sys.argv) > 2 else 5
    here = os.path.dirname(os.path.abspath(__file__))
    scene = hybrid.Scene.from_toml(os.path.join(here, "..", "data", "scenes", "sod.toml"),
                                   [f"initial.resolution={res}"])
    sim = hybrid.Simulation(scene)
    sim.step()  # compile, first forces, one step so the state is not the initial lattice
    g, hy = sim.gas, sim.hydro
    nn = scene.sph.n_neighbours
    stages = {k: [] for k in ("tree", "density", "lists", "divv", "forces")}
    for _ in range(repeats):
        t = time.perf_counter(); tree = build_tree(g.pos); stages["tree"].append(time.perf_counter() - t)
        t = time.perf_counter()
        compute_density(g.pos, g.mass, g.h, kid=hy.kid, n_ngb=nn, box=hy.box, tree=tree)
        stages["density"].append(time.perf_counter() - t)
        t = time.perf_counter(); off, flat = neighbour_lists(tree, g.pos, 2 * g.h, hy.box, True)
        stages["lists"].append(time.perf_counter() - t)
        t = time.perf_counter()
        velocity_derivatives(g.pos, g.vel, g.mass, g.h, g.rho, off, flat, hy.box, hy.kid,
                             g.divv, g.curlv)
        stages["divv"].append(time.perf_counter() - t)
        t = time.perf_counter()
        hydro_forces(g.pos, g.vel, g.mass, g.h, g.rho, g.omega, g.pressure, g.cs, g.divv,
                     g.curlv, off, flat, hy.box, hy.kid, 1.0, 2.0, True, 0, g.acc, g.du,
                     hy.vsig)
        stages["forces"].append(time.perf_counter() - t)
    med = {k: statistics.median(v) for k, v in stages.items()}
    total = sum(med.values())
    threads = numba.get_num_threads()
    print(f"N = {g.n}, neighbours (symmetric list mean) = {np.diff(off).mean():.1f}, "
          f"threads = {threads}")
    for k, v in med.items():
        print(f"  {k:8s} {v * 1e3:8.2f} ms (median of {repeats})")
    print(f"  total    {total * 1e3:8.2f} ms -> {g.n / total:.3e} updates/s, "
          f"{g.n / total / threads:.3e} updates per core-second")


if __name__ == "__main__":
    main()

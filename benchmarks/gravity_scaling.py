"""Tree-gravity cost against N (issue 4: should grow as N log N) and its accuracy against
direct summation, on stretch-mapped n = 3 polytropes (the stars the code simulates), with
SPH smoothing lengths (Wendland C4, 128 neighbours) as softening.

    python benchmarks/gravity_scaling.py [--ns 1000,3000,10000,30000,100000,200000]
"""
import argparse
import math
import statistics
import time

import numpy as np

from hybrid.gravity.direct import direct_gravity
from hybrid.gravity.tree import tree_gravity
from hybrid.sph.density import compute_density
from hybrid.stars.placement import hcp_ball, stretch_map
from hybrid.stars.profiles import polytrope_profile


def main():
    ap = argparse.ArgumentParser()
    ap.add_argument("--ns", default="1000,3000,10000,30000,100000,200000")
    ap.add_argument("--theta", type=float, default=0.5)
    ap.add_argument("--repeats", type=int, default=3)
    a = ap.parse_args()
    prof = polytrope_profile(3.0, 8.0, 3.821)
    rows = []
    for n in (int(x) for x in a.ns.split(",")):
        pos = stretch_map(hcp_ball(n), prof)
        mass = np.full(n, 8.0 / n)
        h = np.full(n, 0.3)
        _, _, _, _, tree = compute_density(pos, mass, h, kid=0, n_ngb=128)
        tree_gravity(tree, pos, mass, h, 0, a.theta)  # compile
        ts = []
        for _ in range(a.repeats):
            t0 = time.perf_counter()
            acc, _ = tree_gravity(tree, pos, mass, h, 0, a.theta)
            ts.append(time.perf_counter() - t0)
        t = statistics.median(ts)
        err = ""
        if n <= 30000:
            a0, _ = direct_gravity(pos, mass, h, 0)
            e = np.linalg.norm(acc - a0, axis=1) / np.linalg.norm(a0, axis=1)
            err = f"{np.sqrt(np.mean(e**2)):.2e}"
        rows.append((n, t))
        print(f"N = {n:7d}  tree {t * 1e3:9.2f} ms  t / (N log2 N) = "
              f"{t / (n * math.log2(n)) * 1e9:6.2f} ns  RMS force error vs direct {err}")
    ns, ts = np.array(rows).T
    slope = np.polyfit(np.log(ns), np.log(ts), 1)[0]
    print(f"log-log slope of cost vs N: {slope:.3f} (N log N over this range: "
          f"{np.polyfit(np.log(ns), np.log(ns * np.log(ns)), 1)[0]:.3f})")


if __name__ == "__main__":
    main()

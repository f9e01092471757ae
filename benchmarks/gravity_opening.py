"""What tree-gravity accuracy costs: the geometric opening angle against the relative
criterion (hybrid.gravity.tree), force errors against direct summation and the walk's time,
on a stretch-mapped n = 3 polytrope of the thesis star (8 Msun, 3.821 Rsun) softened by its
SPH smoothing lengths, or on the gas of a run's snapshot (``--snapshot``: e.g. the late
phase of an encounter, where most of the gas has left the star).

    python benchmarks/gravity_opening.py [--n 20000] [--kernel cubic_spline] [--ngb 40]
        [--snapshot RUN/snapshots/snap_NNNN.h5]

Each criterion is timed both ways the walk can soften (hybrid.gravity.tree): "pairs" (what a
run does: point-mass near field, the softening added over the SPH density pass's pair
lists) and "walk" (each near pair tests the softening itself). The relative criterion's reference |a| is taken from a geometric (theta 0.5) pass, as the
gravity stage takes it from the last step's. Errors are |a - a_direct| / |a_direct| per
particle; E_pot is compared with direct summation's.
"""
import argparse
import statistics
import time

import numpy as np

from hybrid.gravity.direct import direct_gravity
from hybrid.io.snapshot import read_snapshot
from hybrid.gravity.tree import tree_gravity
from hybrid.sph.density import compute_density
from hybrid.kernels import KERNEL_IDS
from hybrid.stars.placement import hcp_ball, stretch_map
from hybrid.stars.profiles import polytrope_profile


def main():
    ap = argparse.ArgumentParser()
    ap.add_argument("--n", type=int, default=20000)
    ap.add_argument("--kernel", default="cubic_spline", choices=sorted(KERNEL_IDS))
    ap.add_argument("--ngb", type=int, default=40)
    ap.add_argument("--repeats", type=int, default=7)
    ap.add_argument("--thetas", default="0.4,0.5,0.6,0.7")
    ap.add_argument("--alphas", default="3e-4,1e-3,2e-3,5e-3")
    ap.add_argument("--snapshot", default=None,
                    help="take the gas (positions, masses, h as a first guess) from this "
                         "snapshot instead of the polytrope; --n is then ignored")
    a = ap.parse_args()
    kid = KERNEL_IDS[a.kernel]
    if a.snapshot:
        gas = read_snapshot(a.snapshot)["gas"]
        if gas is None:
            raise SystemExit(f"error: --snapshot {a.snapshot}: holds no gas")
        pos = np.ascontiguousarray(gas["Coordinates"], np.float64)
        mass = np.ascontiguousarray(gas["Masses"], np.float64)
        h = np.ascontiguousarray(gas["SmoothingLength"], np.float64)
        a.n = pos.shape[0]
    else:
        prof = polytrope_profile(3.0, 8.0, 3.821)
        pos = stretch_map(hcp_ball(a.n), prof)
        mass = np.full(a.n, 8.0 / a.n)
        h = np.full(a.n, 0.3)
    # the density pass's pair lists, rows long enough for the sparse outskirts
    # (a snapshot's gas may be far from uniform: rows as long as the gas then)
    width = a.n if a.snapshot else 16 * a.ngb
    rows, count = np.empty((a.n, width), np.int32), np.empty(a.n, np.int32)
    _, _, _, _, tree = compute_density(pos, mass, h, kid=kid, n_ngb=a.ngb,
                                       lists=(rows, count))
    a0, p0 = direct_gravity(pos, mass, h, kid)
    g0 = np.linalg.norm(a0, axis=1)
    e0 = 0.5 * np.sum(mass * p0)
    a_geo, _ = tree_gravity(tree, pos, mass, h, kid)
    a_ref = np.linalg.norm(a_geo, axis=1)
    print(f"{a.snapshot or 'thesis star'}: N = {a.n}, {a.kernel} with {a.ngb} neighbours, quadrupoles; medians of "
          f"{a.repeats} walks")
    print(f"{'criterion':22s} {'softening':9s} {'time':>9s} {'median':>9s} {'p90':>9s} {'p99':>9s} "
          f"{'max':>9s} {'E_pot':>9s}")
    cases = [(f"geometric theta {t}", float(t), 0.0) for t in a.thetas.split(",")]
    cases += [(f"relative alpha {al}", 0.5, float(al)) for al in a.alphas.split(",")]
    cases = [(name, mode, theta, alpha) for name, theta, alpha in cases
             for mode in ("pairs", "walk")]
    for name, mode, theta, alpha in cases:
        kw = dict(alpha=alpha, a_ref=a_ref) if alpha > 0 else {}
        if mode == "pairs":
            kw["pairs"] = (rows, count)
        tree_gravity(tree, pos, mass, h, kid, theta, **kw)  # compile / warm
        ts = []
        for _ in range(a.repeats):
            t0 = time.perf_counter()
            acc, pot = tree_gravity(tree, pos, mass, h, kid, theta, **kw)
            ts.append(time.perf_counter() - t0)
        err = np.linalg.norm(acc - a0, axis=1) / g0
        de = abs(0.5 * np.sum(mass * pot) / e0 - 1.0)
        print(f"{name:22s} {mode:9s} {statistics.median(ts) * 1e3:6.1f} ms {np.median(err):9.2e} "
              f"{np.percentile(err, 90):9.2e} {np.percentile(err, 99):9.2e} "
              f"{err.max():9.2e} {de:9.2e}")


if __name__ == "__main__":
    main()

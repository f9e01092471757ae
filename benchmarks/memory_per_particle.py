"""Peak resident memory of a coupled run against N: the figure hybrid.resources uses to refuse
a scene the machine cannot hold (star.n_particles too large) before anything is allocated.

Each N runs in its own spawned process (a fresh interpreter, so the peaks do not mix): the
thesis scene, star placed without relaxation, a few steps; the peak RSS (getrusage) less the
interpreter's and numba's own footprint (measured in the same process before the star is
built) is divided by N. Prints one line per N and the slope between the two largest.

    python benchmarks/memory_per_particle.py [--n 5000 20000 80000] [--set key=value ...]
"""
import argparse
import multiprocessing as mp
import resource
from pathlib import Path

SCENES = Path(__file__).resolve().parents[1] / "data" / "scenes"


def _peak_bytes() -> int:
    return resource.getrusage(resource.RUSAGE_SELF).ru_maxrss * 1024   # Linux: kB


def _one(n, sets, q):
    import hybrid

    scene = hybrid.Scene.from_toml(SCENES / "thesis.toml", [
        f"star.n_particles={n}", "star.relax=false", "output.diagnostics_dt=1000",
        "output.snapshot_dt=1000", "output.checkpoint_dt=1000", *sets])
    tiny = hybrid.Simulation(scene.with_overrides(["star.n_particles=200"]))
    tiny.step()       # the kernels loaded: what every run costs before its particles
    base = _peak_bytes()
    sim = hybrid.Simulation(scene)
    for _ in range(3):
        sim.step()
    q.put((n, base, _peak_bytes()))


def main():
    ap = argparse.ArgumentParser()
    ap.add_argument("--n", type=int, nargs="+", default=[5000, 20000, 80000])
    ap.add_argument("--set", action="append", default=[], metavar="KEY=VALUE")
    a = ap.parse_args()
    ctx = mp.get_context("spawn")
    rows = []
    for n in a.n:
        q = ctx.Queue()
        p = ctx.Process(target=_one, args=(n, a.set, q))
        p.start()
        rows.append(q.get())
        p.join()
        n, base, peak = rows[-1]
        print(f"N = {n:7d}: peak {peak / 2**20:8.1f} MiB, before the star {base / 2**20:7.1f} "
              f"MiB, {(peak - base) / n:7.0f} bytes per particle", flush=True)
    if len(rows) >= 2:
        (n1, _, p1), (n2, _, p2) = rows[-2], rows[-1]
        print(f"slope N = {n1}..{n2}: {(p2 - p1) / (n2 - n1):.0f} bytes per particle")


if __name__ == "__main__":
    main()

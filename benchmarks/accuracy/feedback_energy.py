"""Does the feedback ledger close? The thesis scene with the control (accretion.model =
"none") and the feedback models at alpha_E = 100 (thesis Fig. 4.2a), to t_end: the drift of
e_tot - e_fb_cum with feedback must be no larger than the drift of e_tot without it
(issue 7's acceptance: N = 2000, PK, S, T, t = 50).

    python benchmarks/accuracy/feedback_energy.py [--n 2000] [--t-end 50]
        [--models none,PK,S,T] [--out runs/feedback_energy] [--scene thesis.toml]
        [--set key=value ...]

--scene: a scene of data/scenes (thesis.toml, or thesis_sink.toml: the BH a sink, whose
ledger e_acc_cum of the energy the swallowed gas took is then part of what is conserved,
e_tot + e_acc_cum - e_fb_cum; "e_tot" below is e_tot + e_acc_cum).

Each member is a normal run directory under --out (a finished member is read, not rerun).
Drift: max - min over the run of e_tot (- e_fb_cum) over |e_tot(0)| (thesis Fig. 3.1's
measure); also the final value and the feedback energy injected.
"""
import argparse
import time
from pathlib import Path

import numpy as np

import hybrid
from hybrid.io.diagnostics import read_diagnostics

SCENES = Path(__file__).resolve().parents[2] / "data" / "scenes"


def main():
    ap = argparse.ArgumentParser()
    ap.add_argument("--n", type=int, default=2000)
    ap.add_argument("--t-end", type=float, default=50.0)
    ap.add_argument("--models", default="none,PK,S,T")
    ap.add_argument("--alpha-edd", type=float, default=100.0)
    ap.add_argument("--out", default="runs/feedback_energy")
    ap.add_argument("--scene", default="thesis.toml")
    ap.add_argument("--set", action="append", default=[], metavar="KEY=VALUE")
    a = ap.parse_args()
    out = Path(a.out)
    rows = []
    for model in a.models.split(","):
        run = out / model
        sets = [f"star.n_particles={a.n}", f"run.t_end={a.t_end}",
                f"accretion.model={model}", f"accretion.alpha_edd={a.alpha_edd}",
                "output.snapshot_dt=1000", "output.checkpoint_dt=1000", *a.set]
        wall = float("nan")
        done = (run / "diagnostics.csv").exists() and \
            read_diagnostics(run / "diagnostics.csv")["t"][-1] >= a.t_end * (1 - 1e-12)
        if not done:
            t0 = time.perf_counter()
            hybrid.run(SCENES / a.scene, run, overrides=sets, overwrite=True)
            wall = time.perf_counter() - t0
        d = read_diagnostics(run / "diagnostics.csv")
        e0 = abs(d["e_tot"][0])
        e_cons = d["e_tot"] + d["e_acc_cum"]   # e_acc_cum is 0 without a sink
        e = e_cons - d["e_fb_cum"]
        rows.append((model, np.ptp(e_cons) / e0, np.ptp(e) / e0,
                     (e[-1] - e[0]) / e0, d["e_fb_cum"][-1] / e0, int(d["steps"][-1]), wall))
        print(f"{model}: done ({wall:.0f} s)" if not done else f"{model}: read", flush=True)
    print(f"\n{a.scene}, N = {a.n}, alpha_E = {a.alpha_edd:g}, t = 0..{a.t_end:g} "
          f"(each over |e_tot(0)|):")
    print(f"{'model':9s} {'ptp e_tot':>11s} {'ptp e-e_fb':>11s} {'end e-e_fb':>11s} "
          f"{'e_fb_cum':>10s} {'steps':>7s} {'wall s':>7s}")
    for m, p1, p2, end, fb, steps, wall in rows:
        print(f"{m:9s} {p1:11.3e} {p2:11.3e} {end:+11.3e} {fb:10.3e} {steps:7d} {wall:7.0f}")
    control = [r for r in rows if r[0] == "none"]
    if control:
        ref = control[0][1]
        for m, _, p2, *_ in rows:
            if m != "none":
                print(f"{m}: drift of e_tot - e_fb_cum / control's drift of e_tot = "
                      f"{p2 / ref:.2f} ({'MET' if p2 <= ref else 'NOT met'})")


if __name__ == "__main__":
    main()

"""The energy drift of the late phase, where thesis Table 4.1 measures the feedback's heating
as the slope of E (t = 215 to 800): that slope can only show Edot_fb (3.96e-6 E_unit per
t_unit at alpha_E = 100) to 2% if the control run's own drift is below ~1e-7 per t_unit.

    python benchmarks/accuracy/late_drift.py [--scene data/scenes/thesis_sink.toml]
        [--n 2000] [--t-end 300] [--window 150,300] [--out runs/late_drift]
        [--member NAME=KEY=VALUE[;KEY=VALUE...] ...]

Each member is a normal run directory OUT/NAME of the scene (accretion.model = "none"
unless a member sets it) with its own settings; a finished member is read, an unfinished
one resumed from its checkpoint (written every 10 t_unit). Reported per member over the
window [t0, t1]: the conserved energy E = e_tot + e_acc_cum - e_fb_cum, its least-squares
slope per t_unit and its change, both over |E(0)|, and in E_unit; the steps and the wall
time. Default members: the scene as it is ("default"), sph.courant = 0.15 and
gravity.theta = 0.2 (the two knobs of the early floor, docs/log/2026-12-17-energy-floor.md).
"""
import argparse
import time
from pathlib import Path

import numpy as np

import hybrid
from hybrid.io.diagnostics import read_diagnostics

ROOT = Path(__file__).resolve().parents[2]
DEFAULT_MEMBERS = ("default=", "courant0.15=sph.courant=0.15", "theta0.2=gravity.theta=0.2")


def _member(text):
    name, _, sets = text.partition("=")
    if not name:
        raise SystemExit(f"error: --member {text!r}: give NAME=KEY=VALUE[;KEY=VALUE...]")
    return name, [s for s in sets.split(";") if s]


def main():
    ap = argparse.ArgumentParser()
    ap.add_argument("--scene", default=str(ROOT / "data" / "scenes" / "thesis_sink.toml"))
    ap.add_argument("--n", type=int, default=2000)
    ap.add_argument("--t-end", type=float, default=300.0)
    ap.add_argument("--window", default="150,300")
    ap.add_argument("--out", default="runs/late_drift")
    ap.add_argument("--member", action="append", default=None)
    a = ap.parse_args()
    t0w, t1w = (float(x) for x in a.window.split(","))
    out = Path(a.out)
    rows = []
    for name, sets in map(_member, a.member or DEFAULT_MEMBERS):
        run = out / name
        sets = [f"star.n_particles={a.n}", f"run.t_end={a.t_end}", "output.snapshot_dt=1000",
                "output.checkpoint_dt=10", "output.diagnostics_dt=1", *sets]
        wall = float("nan")
        d = read_diagnostics(run / "diagnostics.csv") if (run / "diagnostics.csv").exists() \
            else None
        if d is None or d["t"][-1] < a.t_end * (1 - 1e-12):
            t_start = time.perf_counter()
            if d is not None and (run / "checkpoint.h5").exists():
                sim = hybrid.Simulation.from_checkpoint(run / "checkpoint.h5",
                                                        overrides=[f"run.t_end={a.t_end}"])
            else:
                sim = hybrid.Simulation(hybrid.Scene.from_toml(a.scene, sets), run,
                                        overwrite=True)
            sim.run()
            wall = time.perf_counter() - t_start
            d = read_diagnostics(run / "diagnostics.csv")
        e = d["e_tot"] + d["e_acc_cum"] - d["e_fb_cum"]
        e0 = abs(d["e_tot"][0])
        w = (d["t"] >= t0w) & (d["t"] <= t1w)
        slope = np.polyfit(d["t"][w], e[w], 1)[0]
        change = e[w][-1] - e[w][0]
        rows.append((name, slope, slope / e0, change, change / e0, np.ptp(e) / e0,
                     int(d["steps"][-1]), wall))
        print(f"{name}: {'done' if wall == wall else 'read'}", flush=True)
    print(f"\n{Path(a.scene).name}, N = {a.n}, window t = {t0w:g}..{t1w:g} "
          f"(E = e_tot + e_acc_cum - e_fb_cum):")
    print(f"{'member':14s} {'dE/dt':>11s} {'dE/dt/|E0|':>11s} {'dE':>11s} {'dE/|E0|':>11s} "
          f"{'ptp/|E0|':>10s} {'steps':>7s} {'wall s':>7s}")
    for name, s, sr, c, cr, ptp, steps, wall in rows:
        print(f"{name:14s} {s:+11.3e} {sr:+11.3e} {c:+11.3e} {cr:+11.3e} {ptp:10.3e} "
              f"{steps:7d} {wall:7.0f}")


if __name__ == "__main__":
    main()

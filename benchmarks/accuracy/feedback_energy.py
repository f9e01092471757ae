"""Does the feedback ledger close? The thesis scene with the control (accretion.model =
"none") and the feedback models at alpha_E = 100 (thesis Fig. 4.2a), to t_end: the drift of
e_tot - e_fb_cum with feedback must be no larger than the drift of e_tot without it
(issue 17's acceptance: N = 2000, PK, S, T, t = 50).

    python benchmarks/accuracy/feedback_energy.py [--n 2000] [--t-end 50]
        [--models none,PK,S,T] [--out runs/feedback_energy] [--scene thesis.toml]
        [--separations 10,10.00001,9.99999] [--set key=value ...] [--report-only]
        [--workers 2]

--scene: a scene of data/scenes (thesis.toml, or thesis_sink.toml: the BH a sink, whose
ledger e_acc_cum of the energy the swallowed gas took is then part of what is conserved,
e_tot + e_acc_cum - e_fb_cum; "e_tot" below is e_tot + e_acc_cum).

Each member is a normal run directory under --out (a finished member is read, not rerun;
with --report-only nothing runs, and a member not finished is left out of the table).
Drift: max - min over the run of e_tot (- e_fb_cum) over |e_tot(0)| (thesis Fig. 3.1's
measure); also the final value and the feedback energy injected.

--separations: an ensemble. Where the scheme's own energy error over the run (the floor) is
as large as the energy the feedback injects, one member against one control is decided by
the realisation: moving the start by 1e-6 of the separation changes a control's drift by
tens of percent (docs/log/2026-12-17-energy-floor.md). Each model is then run from every
listed start separation (orbit.separation; members under --out as MODEL_sepVALUE) and the
comparison is of the ensemble means: mean drift of e_tot - e_fb_cum of each model against
the mean drift of e_tot of the controls, with the difference in units of its standard
error sqrt(s_m^2 / n_m + s_c^2 / n_c) (s the sample standard deviations).
"""
import argparse
import multiprocessing
import time
from concurrent.futures import ProcessPoolExecutor, as_completed
from pathlib import Path

import numpy as np

import hybrid
from hybrid.io.diagnostics import read_diagnostics
from hybrid.sweep import available_cores

SCENES = Path(__file__).resolve().parents[2] / "data" / "scenes"


def main():
    ap = argparse.ArgumentParser()
    ap.add_argument("--n", type=int, default=2000)
    ap.add_argument("--t-end", type=float, default=50.0)
    ap.add_argument("--models", default="none,PK,S,T")
    ap.add_argument("--alpha-edd", type=float, default=100.0)
    ap.add_argument("--out", default="runs/feedback_energy")
    ap.add_argument("--scene", default="thesis.toml")
    ap.add_argument("--separations", default=None,
                    help="comma-separated start separations (Rsun): an ensemble per model")
    ap.add_argument("--set", action="append", default=[], metavar="KEY=VALUE")
    ap.add_argument("--report-only", action="store_true",
                    help="read the finished members, run none")
    ap.add_argument("--workers", type=int, default=1,
                    help="members run side by side, each in its own (spawned) process "
                         "on cores / workers threads")
    a = ap.parse_args()
    out = Path(a.out)
    seps = a.separations.split(",") if a.separations else [None]
    for sep in seps:
        try:
            ok = sep is None or float(sep) > 0
        except ValueError:
            ok = False
        if not ok:
            ap.error(f"--separations: {sep!r} is not a positive separation (Rsun)")
    members = []            # (model, separation, run directory, overrides)
    for sep, model in [(s, m) for s in seps for m in a.models.split(",")]:
        run = out / (model if sep is None else f"{model}_sep{sep}")
        sets = [f"star.n_particles={a.n}", f"run.t_end={a.t_end}",
                f"accretion.model={model}", f"accretion.alpha_edd={a.alpha_edd}",
                "output.snapshot_dt=1000", "output.checkpoint_dt=1000", *a.set]
        if sep is not None:
            sets.append(f"orbit.separation={sep}")
        members.append((model, sep, run, sets))
    todo = [m for m in members if not finished(m[2], a.t_end)]
    walls = {}
    if todo and not a.report_only:
        walls = run_members(a.scene, todo, a.workers)
    rows = []
    for model, sep, run, _ in members:
        if not finished(run, a.t_end):
            print(f"{run.name}: not finished, left out", flush=True)
            continue
        d = read_diagnostics(run / "diagnostics.csv")
        e0 = abs(d["e_tot"][0])
        e_cons = d["e_tot"] + d["e_acc_cum"]   # e_acc_cum is 0 without a sink
        e = e_cons - d["e_fb_cum"]
        rows.append((model, sep, np.ptp(e_cons) / e0, np.ptp(e) / e0,
                     (e[-1] - e[0]) / e0, d["e_fb_cum"][-1] / e0, int(d["steps"][-1]),
                     walls.get(str(run), float("nan"))))
    print(f"\n{a.scene}, N = {a.n}, alpha_E = {a.alpha_edd:g}, t = 0..{a.t_end:g} "
          f"(each over |e_tot(0)|):")
    print(f"{'model':9s} {'separation':>10s} {'ptp e_tot':>11s} {'ptp e-e_fb':>11s} "
          f"{'end e-e_fb':>11s} {'e_fb_cum':>10s} {'steps':>7s} {'wall s':>7s}")
    for m, sep, p1, p2, end, fb, steps, wall in rows:
        w = "-" if np.isnan(wall) else f"{wall:.0f}"   # "-": read, not run here
        print(f"{m:9s} {sep or 'scene':>10s} {p1:11.3e} {p2:11.3e} {end:+11.3e} {fb:10.3e} "
              f"{steps:7d} {w:>7s}")
    if seps == [None]:
        control = [r for r in rows if r[0] == "none"]
        if control:
            ref = control[0][2]
            for m, _, _, p2, *_ in rows:
                if m != "none":
                    print(f"{m}: drift of e_tot - e_fb_cum / control's drift of e_tot = "
                          f"{p2 / ref:.2f} ({'MET' if p2 <= ref else 'NOT met'})")
        return
    ensemble_report(rows)


def finished(run: Path, t_end: float) -> bool:
    return (run / "diagnostics.csv").exists() and \
        read_diagnostics(run / "diagnostics.csv")["t"][-1] >= t_end * (1 - 1e-12)


def _run_one(scene: str, run: str, sets: list, threads: int) -> float:
    """One member (in a worker process when --workers > 1); its wall time."""
    import numba

    numba.set_num_threads(max(1, min(threads, numba.config.NUMBA_NUM_THREADS)))
    t0 = time.perf_counter()
    hybrid.run(SCENES / scene, Path(run), overrides=sets, overwrite=True)
    return time.perf_counter() - t0


def run_members(scene: str, todo, workers: int) -> dict:
    """Run the members not finished, one after another or on ``workers`` processes (spawn
    start method: numba's threading layer does not survive a fork); wall times by run."""
    cores = available_cores()
    walls = {}
    if workers <= 1:
        for _, _, run, sets in todo:
            walls[str(run)] = _run_one(scene, str(run), sets, cores)
            print(f"{run.name}: done ({walls[str(run)]:.0f} s)", flush=True)
        return walls
    threads = max(1, cores // workers)
    with ProcessPoolExecutor(max_workers=workers,
                             mp_context=multiprocessing.get_context("spawn")) as pool:
        futures = {pool.submit(_run_one, scene, str(run), sets, threads): run
                   for _, _, run, sets in todo}
        for f in as_completed(futures):
            run = futures[f]
            walls[str(run)] = f.result()
            print(f"{run.name}: done ({walls[str(run)]:.0f} s)", flush=True)
    return walls


def ensemble_report(rows):
    """Means over the realisations: each model's drift of e_tot - e_fb_cum against the
    controls' drift of e_tot, the difference in units of its standard error."""
    by_model = {}
    for m, _, _, p2, *_ in rows:
        by_model.setdefault(m, []).append(p2)
    print("\nensemble (drift over |e_tot(0)|; mean, sample standard deviation, members):")
    for m, v in by_model.items():
        v = np.asarray(v)
        sd = v.std(ddof=1) if len(v) > 1 else float("nan")
        print(f"{m:9s} mean {v.mean():.3e}  sd {sd:.2e}  n {len(v)}")
    if "none" not in by_model or len(by_model["none"]) < 2:
        print("no ensemble of controls (model none, >= 2 members): no comparison")
        return
    c = np.asarray(by_model["none"])
    for m, v in by_model.items():
        if m == "none":
            continue
        v = np.asarray(v)
        if len(v) < 2:
            print(f"{m}: {len(v)} member, no spread: no comparison")
            continue
        diff = v.mean() - c.mean()
        se = np.sqrt(v.var(ddof=1) / len(v) + c.var(ddof=1) / len(c))
        verdict = "MET" if diff <= 0 else ("within 2 standard errors" if diff <= 2 * se
                                           else "NOT met")
        print(f"{m}: mean drift / controls' mean drift = {v.mean() / c.mean():.2f}, "
              f"difference {diff:+.2e} = {diff / se:+.2f} standard errors ({verdict})")


if __name__ == "__main__":
    main()

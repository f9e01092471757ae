"""Where a run's conserved energy goes, step by step: continue a checkpoint one step at a
time and take, after every step, E = e_tot + e_acc_cum - e_fb_cum with the self-gravity's
E_pot summed directly (hybrid.analysis.diagnostics.conserved_energy_direct), so that its
change over a step is the step's own error (no walk's potential error in it).

    python benchmarks/accuracy/ledger_audit.py RUN_DIR [--t 50] [--csv FILE]

The run continues with its outputs in a scratch directory; RUN_DIR is not touched. Per step it records
dE, the feedback the ledger booked (dt/2 (D_start + D_end)), whether the model's set was
empty at either end, the swallows, the fast particles and how much of the heating they
received, and prints dE summed by class of step (steps with a swallow, steps where the set
filled or emptied, steps with heated fast particles, the rest), each per t_unit and as a
fraction of the booked feedback. With --csv the per-step table is written too.
"""
from __future__ import annotations

import argparse
import tempfile
from pathlib import Path

import numpy as np

import hybrid
from hybrid.analysis.diagnostics import conserved_energy_direct


def audit(run_dir: Path, t_span: float) -> dict[str, np.ndarray]:
    # the continuation's outputs go to a scratch directory, not RUN_DIR
    scratch = tempfile.TemporaryDirectory(prefix="ledger_audit_")
    sim = hybrid.Simulation.from_checkpoint(run_dir, ["run.t_end=1e5"], out=scratch.name)
    t_end = sim.t + t_span
    acc = sim.stages.accretion
    st = sim.state
    rows = {k: [] for k in ("t", "dt", "de", "booked", "d_start", "d_end", "swallowed",
                            "de_acc", "n_fast", "fb_fast", "n_fb", "n_gas")}
    e_prev = conserved_energy_direct(sim)
    while sim.t < t_end * (1 - 1e-12):
        fb0, n_acc0, e_acc0 = st.e_fb_cum, st.n_acc, st.e_acc_cum
        sim.step()
        e = conserved_energy_direct(sim)
        gas = sim.gas
        fast = sim.bridge.state.fast if sim.bridge.state is not None else np.zeros(gas.n, bool)
        du_fb = gas.du_fb if acc is not None else np.zeros(gas.n)
        rows["t"].append(sim.t)
        rows["dt"].append(st.dt)
        rows["de"].append(e - e_prev)
        rows["booked"].append(st.e_fb_cum - fb0)
        rows["d_start"].append(acc._deposited_start if acc is not None else 0.0)
        rows["d_end"].append(acc.deposited if acc is not None else 0.0)
        rows["swallowed"].append(st.n_acc - n_acc0)
        rows["de_acc"].append(st.e_acc_cum - e_acc0)
        rows["n_fast"].append(int(fast.sum()))
        rows["fb_fast"].append(float(gas.mass[fast] @ du_fb[fast]))
        rows["n_fb"].append(acc.n_fb if acc is not None else 0)
        rows["n_gas"].append(gas.n)
        e_prev = e
    sim.close()
    scratch.cleanup()
    return {k: np.asarray(v) for k, v in rows.items()}


def summary(r: dict[str, np.ndarray]) -> list[str]:
    span = float(r["t"][-1] - r["t"][0] + r["dt"][0])
    booked = float(r["booked"].sum())
    switch = (r["d_start"] == 0.0) != (r["d_end"] == 0.0)
    classes = {
        "swallow": r["swallowed"] > 0,
        "set filled/emptied": switch & (r["swallowed"] == 0),
        "heated fast particles": (r["fb_fast"] > 0) & ~switch & (r["swallowed"] == 0),
    }
    rest = np.ones(r["t"].size, bool)
    for sel in classes.values():
        rest &= ~sel
    classes["the rest"] = rest
    lines = [f"t = {r['t'][0] - r['dt'][0]:.6g} .. {r['t'][-1]:.6g}: {r['t'].size} steps, "
             f"feedback booked {booked:.4e} E_unit ({booked / span:.4e} per t_unit), "
             f"dE {r['de'].sum():.4e} ({r['de'].sum() / span:.4e} per t_unit"
             + (f", {r['de'].sum() / booked:+.4f} of the booked feedback" if booked else "")
             + ")"]
    for name, sel in classes.items():
        de = float(r["de"][sel].sum())
        lines.append(f"  {name:24s} {int(sel.sum()):6d} steps  dE {de:+.4e} "
                     f"({de / span:+.3e} per t_unit"
                     + (f", {de / booked:+.4f} of booked" if booked else "")
                     + f"), booked there {float(r['booked'][sel].sum()):.4e}")
    return lines


def main():
    ap = argparse.ArgumentParser(description=__doc__.split("\n\n")[0])
    ap.add_argument("run_dir", type=Path)
    ap.add_argument("--t", type=float, default=50.0, help="t_unit to continue for")
    ap.add_argument("--csv", type=Path)
    a = ap.parse_args()
    r = audit(a.run_dir, a.t)
    print("\n".join(summary(r)))
    if a.csv is not None:
        names = list(r)
        np.savetxt(a.csv, np.column_stack([r[k] for k in names]), delimiter=",",
                   header=",".join(names), comments="")


if __name__ == "__main__":
    main()

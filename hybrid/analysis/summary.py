"""Short summaries of a run directory and of a snapshot (``hybrid info RUN_DIR | SNAPSHOT``).

A run directory (DESIGN.md): its resolved scene, diagnostics.csv, checkpoint.h5 and
snapshots tell how far it got, how many particles it has, where the mass went, how well the
energy held (e_tot + e_acc_cum - e_fb_cum, what the ledgers say is conserved), which stages
ran, how long it took and whether it finished. Every figure is read from the files; nothing
is recomputed.
"""
from __future__ import annotations

import json
from pathlib import Path

import h5py
import numpy as np

from hybrid.analysis.diagnostics import conserved_energy
from hybrid.provenance import describe

__all__ = ["run_summary", "snapshot_summary", "format_duration"]


def run_summary(run_dir: str | Path) -> list[str]:
    """Lines describing the run in ``run_dir`` (ValueError if it holds no run)."""
    from hybrid.io.diagnostics import read_diagnostics
    from hybrid.pipeline import build_stages
    from hybrid.scene import Scene

    run_dir = Path(run_dir)
    if not (run_dir / "scene.toml").is_file():
        raise ValueError(f"{run_dir}: not a run directory (no scene.toml)")
    scene = Scene.from_toml(run_dir / "scene.toml")
    lines = [f"run {scene.run.name} in {run_dir}"]
    t_end = scene.run.t_end
    diag = run_dir / "diagnostics.csv"
    d = read_diagnostics(diag) if diag.is_file() and diag.stat().st_size else None
    ckpt = run_dir / "checkpoint.h5"
    t_ckpt = n_gas = wall = None
    code = []
    if ckpt.is_file():
        with h5py.File(ckpt, "r") as f:
            t_ckpt = float(f["run"].attrs["t"])
            extra = json.loads(f["run"].attrs["extra_json"])
            wall = extra.get("wall_s")
            code = extra.get("code", [])
            n_gas = int(f["gas/mass"].shape[0]) if "gas" in f else 0
    if d is None or d["t"].size == 0:
        lines.append("  no diagnostics rows yet")
        return lines
    t = float(d["t"][-1])
    finished = t >= t_end * (1 - 1e-12)
    state = "finished" if finished else "not finished"
    lines.append(f"  t = {t:.6g} of run.t_end = {t_end:g} t_unit ({state}), "
                 f"{int(d['steps'][-1])} steps, {d['t'].size} diagnostics rows")
    if t_ckpt is not None:
        resume = "" if finished else f"; `hybrid resume {run_dir}` continues from there"
        lines.append(f"  last checkpoint at t = {t_ckpt:.6g}{resume}")
    if wall is not None:
        lines.append(f"  wall time to the last checkpoint {wall:.1f} s"
                     + (f" ({wall / t_ckpt:.3g} s per t_unit)" if t_ckpt else ""))
    if code:
        lines.append("  code: " + "; ".join(
            f"hybrid {describe(c)} from t = {c.get('from_t', 0.0):.6g}" for c in code))
    if n_gas is not None:
        lines.append(f"  gas particles {n_gas}")
    if "bh_mass" in d and d["bh_mass"][-1] > 0:
        lines.append(f"  BH mass {d['bh_mass'][0]:.6g} -> {d['bh_mass'][-1]:.6g} Msun")
    if "m_bound_bh" in d and (d["m_bound_bh"][-1] or d["m_bound_star"][-1]):
        lines.append(f"  gas bound to the BH / to the star / unbound: "
                     f"{d['m_bound_bh'][-1]:.4g} / {d['m_bound_star'][-1]:.4g} / "
                     f"{d['m_unbound'][-1]:.4g} Msun")
    if "n_acc" in d and d["n_acc"][-1] > 0:
        lines.append(f"  swallowed by the sink: {int(d['n_acc'][-1])} particles, "
                     f"{d['m_acc_cum'][-1]:.4g} Msun")
    if "e_fb_cum" in d and d["e_fb_cum"][-1] != 0:
        lines.append(f"  feedback energy injected e_fb_cum = {d['e_fb_cum'][-1]:.6g} E_unit")
    e = conserved_energy(d)
    e0 = e[0]
    rel = np.abs(e - e0) / abs(e0) if e0 else np.zeros_like(e)
    lines.append(f"  energy: e_tot {d['e_tot'][0]:.8g} -> {d['e_tot'][-1]:.8g} E_unit; "
                 f"e_tot + e_acc_cum - e_fb_cum changed by {rel[-1]:.3e} of |E0| at the end, "
                 f"at most {rel.max():.3e} (t = {d['t'][int(np.argmax(rel))]:.4g})")
    try:
        names = build_stages(scene).names()
        lines.append(f"  stages: {', '.join(names)}")
    except Exception as exc:  # a scene of another version: report, do not fail the summary
        lines.append(f"  stages: cannot be built here ({exc})")
    n_snap = len(list((run_dir / "snapshots").glob("snap_*.h5")))
    crash = (run_dir / "snapshots" / "crash.h5").is_file()
    lines.append(f"  snapshots {n_snap}" + ("; a crash snapshot (the run stopped on a "
                                             "numerical error)" if crash else ""))
    return lines


def snapshot_summary(path: str | Path) -> list[str]:
    """Lines describing one snapshot file (ValueError if it is not one)."""
    path = Path(path)
    try:
        f = h5py.File(path, "r")
    except OSError as exc:
        raise ValueError(f"{path}: not an HDF5 file ({exc})") from None
    with f:
        if "Header" not in f:
            raise ValueError(f"{path}: not a hybrid snapshot (no Header group)")
        hdr = f["Header"].attrs
        name = f["Parameters"].attrs.get("run:name", "?") if "Parameters" in f else "?"
        lines = [f"snapshot {path} of run {name}: t = {float(hdr['Time']):.6g} t_unit"]
        if "PartType0" in f:
            g = f["PartType0"]
            m = g["Masses"][()]
            v = g["Velocities"][()]
            u = g["InternalEnergy"][()]
            e_kin = 0.5 * float(np.sum(m * np.einsum("ij,ij->i", v, v)))
            lines.append(f"  gas: N = {m.size}, mass {m.sum():.6g} Msun, E_kin {e_kin:.6g}, "
                         f"E_int {float(np.sum(m * u)):.6g} E_unit, h "
                         f"{g['SmoothingLength'][()].min():.3g}..."
                         f"{g['SmoothingLength'][()].max():.3g} Rsun")
        for ptype, what in ((5, "BH"), (4, "other point masses")):
            key = f"PartType{ptype}"
            if key in f:
                masses = ", ".join(f"{x:.6g}" for x in f[key]["Masses"][()])
                lines.append(f"  {what}: {masses} Msun")
    return lines


def format_duration(seconds: float) -> str:
    """A wall time for a progress line: seconds below 2 min, minutes below 2 h, then hours."""
    if seconds < 120:
        return f"{seconds:.0f} s"
    if seconds < 7200:
        return f"{seconds / 60:.1f} min"
    return f"{seconds / 3600:.1f} h"

"""The thesis-scene acceptance figures (issue 5) from a run directory's diagnostics.csv:
first periastron (minimum sep_core), total energy error, linear momentum (gas + BH) against
its scale, and the bound-mass split at the end. Run the scene first, e.g.

    hybrid run data/scenes/thesis.toml --out runs/thesis --set run.t_end=100
    python benchmarks/accuracy/thesis_encounter.py runs/thesis

(the diagnostics are flushed row by row, so a run still going can be read).
"""
import sys
from pathlib import Path

import numpy as np

from hybrid.io.diagnostics import read_diagnostics
from hybrid.io.snapshot import read_snapshot

run = Path(sys.argv[1])
d = read_diagnostics(run / "diagnostics.csv")
e = d["e_tot"]
p = np.stack([d["px"], d["py"], d["pz"]], axis=1)
# momentum scale: sum m |v| of gas and point masses in the first snapshot
s = read_snapshot(sorted((run / "snapshots").glob("snap_*.h5"))[0])
scale = sum(np.sum(g["Masses"] * np.linalg.norm(g["Velocities"], axis=1))
            for g in (s["gas"], s["bh"], s["points"]) if g is not None)
# first periastron: the first minimum of sep_core (it falls from the start until then; a later
# passage can come closer, and once the remnant has dissolved sep_core follows the BH's clump)
sep = d["sep_core"]
rising = np.flatnonzero(np.diff(sep) > 0.0)
i = int(rising[0]) if rising.size else int(np.argmin(sep))
print(f"t = {d['t'][-1]:g} after {int(d['steps'][-1])} steps (last dt {d['dt'][-1]:.2e})")
print(f"first periastron: sep_core = {sep[i]:.3f} Rsun at t = {d['t'][i]:.2f} "
      f"(diagnostics every {d['t'][1] - d['t'][0]:g})")
gone = np.flatnonzero(d["m_bound_star"] < 0.01 * d["m_bound_star"][0])
if gone.size:
    print(f"bound remnant first below 1% of the star at t = {d['t'][gone[0]]:.1f}")
print(f"max |E/E0 - 1| = {np.max(np.abs(e / e[0] - 1)):.2e}")
for t_mark in (10.0, 50.0, 100.0):
    sel = d["t"] <= t_mark + 1e-9
    if d["t"][-1] >= t_mark:
        print(f"  to t = {t_mark:g}: {np.max(np.abs(e[sel] / e[0] - 1)):.2e}")
print(f"max |p - p0| = {np.max(np.abs(p - p[0])):.2e} (scale sum m|v| = {scale:.3g}: "
      f"{np.max(np.abs(p - p[0])) / scale:.1e} of it)")
print(f"bound to BH {d['m_bound_bh'][-1]:.3f}, to the remnant {d['m_bound_star'][-1]:.3f}, "
      f"unbound {d['m_unbound'][-1]:.3f} Msun")

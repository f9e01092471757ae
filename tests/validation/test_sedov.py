"""Sedov-Taylor blast against the similarity solution (hybrid.analytic.sedov) at t = 0.1.

Run at 32^3 = 32768 particles (the scene's default is 46^3 ~ 1e5) to keep the suite short.
The shock position: SPH spreads the jump over about a kernel, its density peak lying inside
the shock radius R and its outer flank's half height (halfway from the peak to the ambient
density) outside; R must lie between them, the front be narrower than h there, and the
midpoint of the two be R to 1% (an energy 5% off moves R by 1%, R ~ E^(1/5)). Measured
2026-12-17 at ece4390 (R = 0.4585): at 32^3 the peak 0.4425 (-3.5%), the half height 0.4744
(+3.5%, 0.42 h out), midpoint -0.01%, front 0.84 h; at 36^3 -2.4%, +3.1% (0.43 h), midpoint
+0.35%, 0.76 h. At 32^3 the radial density profile's L1 error against the similarity
solution 0.121 (0.108 at 36^3; bins of 0.005 out to r = 0.5; the SPH shock peaks at 2.38
where the exact one jumps to 4); energy -5.2e-4; the undisturbed density beyond r = 0.6
1.0019 (the lattice's SPH density at t = 0).
"""
import numpy as np
import pytest

import hybrid
from hybrid.analytic.sedov import sedov_profile, sedov_radius


@pytest.mark.slow
def test_sedov_blast(scenes_dir):
    scene = hybrid.Scene.from_toml(scenes_dir / "sedov.toml", ["initial.resolution=32"])
    sim = hybrid.Simulation(scene).run()
    gas, d = sim.gas, sim.diagnostics
    r = np.linalg.norm(gas.pos, axis=1)
    # radially binned mean density, bins of 0.005; the peak bin's centre
    edges = np.arange(0.0, 0.5 + 1e-12, 0.005)
    k = np.digitize(r, edges) - 1
    inside = k < len(edges) - 1
    sums = np.bincount(k[inside], weights=gas.rho[inside], minlength=len(edges) - 1)
    counts = np.bincount(k[inside], minlength=len(edges) - 1)
    profile = np.where(counts > 0, sums / np.maximum(counts, 1), 0.0)
    centres = 0.5 * (edges[:-1] + edges[1:])
    i_peak = int(np.argmax(profile))
    r_peak = centres[i_peak]
    r_exact = sedov_radius(sim.t, 1.0, 1.0, 5 / 3)
    rho_exact, _, _ = sedov_profile(centres, sim.t, 1.0, 1.0, 5 / 3)
    l1 = np.mean(np.abs(profile - rho_exact))
    # the undisturbed gas beyond the shock and its kernels (R = 0.4585, 2h ~ 0.09): the L1
    # above is dominated by the smeared shock and let a kernel normalised 20% low pass
    # (2026-12-17); the ambient density is 1.0019 on the lattice at t = 0 (measured)
    ambient = float(np.mean(gas.rho[r > 0.6]))
    # the outer flank's half height, interpolated between the bins that straddle it
    half = 0.5 * (profile[i_peak] + ambient)
    j = i_peak + int(np.argmax(profile[i_peak:] < half))
    r_half = centres[j - 1] + (half - profile[j - 1]) * (centres[j] - centres[j - 1]) / (
        profile[j] - profile[j - 1])
    h_front = float(np.median(gas.h[np.abs(r - r_exact) < 0.02]))
    r_mid = 0.5 * (r_peak + r_half)
    e = d["e_tot"]
    p_scale = np.sum(gas.mass * np.linalg.norm(gas.vel, axis=1))
    p = np.array([d["px"][-1], d["py"][-1], d["pz"][-1]])
    # every check reported at once, so that a failure shows all the figures
    failed = [msg for ok, msg in (
        (r_peak < r_exact < r_half and r_half - r_peak < h_front,
         f"front from {r_peak:.4f} to {r_half:.4f} (h {h_front:.4f}), shock {r_exact:.4f}"),
        (abs(r_mid / r_exact - 1) < 0.01, f"front's midpoint {r_mid:.4f}, shock {r_exact:.4f}"),
        (l1 < 0.22, f"L1 density error {l1:.4f}"),
        (abs(ambient - 1.0) < 5e-3, f"ambient density {ambient:.5f}"),
        (abs(e[-1] / e[0] - 1) < 1e-3, f"total energy {e[-1] / e[0] - 1:+.2e}"),
        (np.all(np.abs(p) < 1e-12 * p_scale), "linear momentum"),
    ) if not ok]
    assert not failed, "; ".join(failed)

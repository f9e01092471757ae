"""Relax an SPH star (no cache) and time it; optionally evolve it in isolation for 10
dynamical times and report the issue-4 criteria (mass radii, density error, energy).

    python benchmarks/star_relax.py [--n 10000] [--profile polytrope|PATH] [--evolve]
"""
import argparse
import math
import os
import tempfile
import time
from pathlib import Path

import numpy as np

import hybrid
from hybrid.stars.build import build_star
from hybrid.units import get_units

SCENES = Path(__file__).resolve().parent.parent / "data" / "scenes"


def mass_radii(gas, fractions=(0.5, 0.9)):
    r = np.linalg.norm(gas.pos - np.average(gas.pos, axis=0, weights=gas.mass), axis=1)
    o = np.argsort(r)
    cm = np.cumsum(gas.mass[o]) / gas.mass.sum()
    return np.array([r[o][np.searchsorted(cm, f)] for f in fractions]), r, o, cm


def density_error(gas, profile):
    """RMS relative density error against the profile inside 90% of the mass."""
    _, r, o, cm = mass_radii(gas)
    sel = cm < 0.9
    ref = np.interp(r[o][sel], profile.r, profile.rho)
    return float(np.sqrt(np.mean((gas.rho[o][sel] / ref - 1) ** 2)))


def main():
    ap = argparse.ArgumentParser()
    ap.add_argument("--n", type=int, default=10000)
    ap.add_argument("--profile", default="polytrope")
    ap.add_argument("--evolve", action="store_true")
    a = ap.parse_args()
    sets = [f"star.n_particles={a.n}"]
    if a.profile != "polytrope":
        sets += [f"star.profile='{Path(a.profile).resolve()}'", "star.radius=3.8215",
                 "eos.kind='ideal+radiation'", "units.constants='starsmasher'"]
    scene = hybrid.Scene.from_toml(SCENES / "star.toml", sets)
    units = get_units(scene.units.constants)
    with tempfile.TemporaryDirectory() as cache:
        # an empty cache: this relaxes (timed) and stores the star, which the isolated run
        # below then reads back instead of relaxing again
        os.environ["HYBRID_CACHE"] = cache
        t0 = time.perf_counter()
        gas, profile, info = build_star(scene, units, log=None)
        wall = time.perf_counter() - t0
        print(f"relax N = {gas.n} ({profile.source}): {wall:.1f} s wall, {info['steps']} "
              f"steps, {info['t_relax_tdyn']:.2f} t_dyn, E_kin/|E_pot| = "
              f"{info['ekin_over_epot']:.2e}")
        radii, *_ = mass_radii(gas)
        print(f"  relaxed: r50 = {radii[0]:.4f} (profile {profile.radius_enclosing(0.5):.4f}), "
              f"r90 = {radii[1]:.4f} (profile {profile.radius_enclosing(0.9):.4f}), "
              f"RMS density error inside 90% of the mass {density_error(gas, profile):.3f}")
        if not a.evolve:
            return
        t_dyn = math.sqrt(scene.star.radius**3 / scene.star.mass)
        run = scene.with_overrides([f"run.t_end={10 * t_dyn}",
                                    f"output.diagnostics_dt={t_dyn}"])
        t0 = time.perf_counter()
        sim = hybrid.Simulation(run).run()
        wall = time.perf_counter() - t0
        assert "cached" in sim.star_info, "the run should have read the relaxed star back"
    after, *_ = mass_radii(sim.gas)
    e = sim.diagnostics["e_tot"]
    print(f"evolved 10 t_dyn: {sim.state.steps} steps, {wall:.1f} s; r50, r90 change "
          f"{after[0] / radii[0] - 1:+.4f}, {after[1] / radii[1] - 1:+.4f}; max |dE/E| "
          f"{np.max(np.abs(e / e[0] - 1)):.2e}; RMS density error "
          f"{density_error(sim.gas, profile):.3f}")


if __name__ == "__main__":
    main()

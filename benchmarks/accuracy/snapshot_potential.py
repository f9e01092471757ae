"""The energy diagnostic's own error: the gas self-potential energy the tree gives (as the
run's diagnostics compute it) against direct summation, on every snapshot of a run.

    python benchmarks/accuracy/snapshot_potential.py RUN_DIR [--theta 0.5,0.2]

A drift of e_tot smaller than the change of this error between two snapshots is the
diagnostic's, not the dynamics' (docs/log/2026-12-17-late-drift.md). Each snapshot's
smoothing lengths are solved again from its positions (the hydro's density pass), then
E_pot = 1/2 sum m phi by the tree at each theta (quadrupoles, as the run) and by
hybrid.gravity.direct (O(N^2): a few seconds at N = 1e4).
"""
import argparse
import glob
import warnings
from pathlib import Path

import numpy as np

import hybrid
from hybrid.gravity.direct import direct_gravity
from hybrid.gravity.self_gravity import SelfGravity
from hybrid.io.snapshot import read_snapshot
from hybrid.scene import GravityParams
from hybrid.sph.hydro import Hydro
from hybrid.state import GasState
from hybrid.units import get_units


def main():
    ap = argparse.ArgumentParser()
    ap.add_argument("run_dir")
    ap.add_argument("--theta", default="0.5,0.2")
    a = ap.parse_args()
    run = Path(a.run_dir)
    with warnings.catch_warnings():
        warnings.simplefilter("ignore", UserWarning)
        scene = hybrid.Scene.from_toml(run / "scene.toml")
    units = get_units(scene.units.constants)
    thetas = [float(x) for x in a.theta.split(",")]
    base = scene.gravity or GravityParams()
    print(f"{'snapshot':14s} {'t':>8s} {'N':>6s} {'E_pot direct':>14s} "
          + " ".join(f"{'tree ' + str(th) + ' - direct':>20s}" for th in thetas))
    for path in sorted(glob.glob(str(run / "snapshots" / "snap_*.h5"))):
        snap = read_snapshot(path)
        g = snap["gas"]
        if len(g["Masses"]) < 2:
            continue
        gas = GasState(pos=g["Coordinates"], vel=g["Velocities"], mass=g["Masses"],
                       u=g["InternalEnergy"], h=g["SmoothingLength"], rho=g["Density"],
                       mu=g["MeanMolecularWeight"])
        hydro = Hydro(scene.sph, scene.eos, units, self_gravity=True)
        hydro.compute(gas)
        diffs = []
        _, pot = direct_gravity(gas.pos, gas.mass, gas.h, hydro.kid)
        e_direct = 0.5 * float(np.sum(gas.mass * pot))
        for th in thetas:
            grav = SelfGravity(GravityParams(**{**base.__dict__, "theta": th}), hydro.kid,
                               hydro)
            grav.compute(gas)
            diffs.append(grav.energy(gas) - e_direct)
        print(f"{Path(path).name:14s} {float(snap['time']):8.4g} {gas.n:6d} {e_direct:14.7f} "
              + " ".join(f"{x:+20.3e}" for x in diffs), flush=True)


if __name__ == "__main__":
    main()

"""Results do not depend on the numba thread count (1 vs 2 threads, 1e-12 relative)."""
import json
import os
import subprocess
import sys

import numpy as np
import pytest

SCRIPT = r"""
import json, sys, numpy as np, hybrid
scene = hybrid.Scene.from_toml(sys.argv[1], json.loads(sys.argv[2]))
sim = hybrid.Simulation(scene).run()
order = np.argsort(sim.gas.ids)
print(json.dumps({"pos": sim.gas.pos[order].ravel().tolist(),
                  "u": sim.gas.u[order].tolist(), "steps": sim.state.steps,
                  "n_sub": int(np.max(sim.diagnostics["n_sub"])),
                  "pm": (sim.point_mass_state() or {"positions": np.zeros(1)})["positions"].ravel().tolist()}))
"""


def _run(threads, scene, sets):
    env = dict(os.environ, NUMBA_NUM_THREADS=str(threads))
    res = subprocess.run([sys.executable, "-c", SCRIPT, str(scene), json.dumps(sets)], env=env,
                         capture_output=True, text=True, timeout=600)
    assert res.returncode == 0, res.stderr
    return json.loads(res.stdout.strip().splitlines()[-1])


@pytest.mark.parametrize("name, sets", [
    ("sod", ["initial.resolution=24", "run.t_end=0.02", "output.diagnostics_dt=0.01"]),
    # self-gravity (tree + softening grad-h terms) through the start of the collapse
    ("evrard", ["initial.n_particles=600", "run.t_end=0.1", "output.diagnostics_dt=0.05"]),
    # the coupled Bridge (gas <-> BH kicks, chunked sums) with the BH inside the star: the
    # gas around it takes the coupling substeps (serial pair sums of the fast particles)
    ("thesis", ["star.n_particles=300", "orbit.periastron=1.0", "orbit.separation=2.0",
                "run.t_end=0.3", "output.diagnostics_dt=0.1"]),
    # the same on the split's levels of substeps (hybrid.bridge; the limiter, the levels'
    # excluded pairs): up to 3 levels, more than one in 37 of its 60 steps (2026-12-18)
    ("thesis", ["star.n_particles=300", "orbit.periastron=1.0", "orbit.separation=2.0",
                "run.t_end=0.3", "output.diagnostics_dt=0.1", "timestep.levels=4"]),
])
def test_one_vs_two_threads(scenes_dir, name, sets):
    scene = scenes_dir / f"{name}.toml"
    a, b = _run(1, scene, sets), _run(2, scene, sets)
    assert a["steps"] == b["steps"] and a["n_sub"] == b["n_sub"]
    if name == "thesis":
        assert a["n_sub"] > 1, "the case is meant to exercise the substeps"
    for key in ("pos", "u", "pm"):
        x, y = np.array(a[key]), np.array(b[key])
        assert np.max(np.abs(x - y)) <= 1e-12 * np.max(np.abs(x)), key

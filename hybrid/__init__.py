"""hybrid: coupled N-body (REBOUND/IAS15) + SPH (numba) simulations of stars meeting black
holes, with sub-grid accretion feedback on the black hole.

Public API::

    import hybrid
    scene = hybrid.Scene.from_toml("data/scenes/orbit.toml", ["orbit.periastron=2.0"])
    sim = hybrid.Simulation(scene)          # or hybrid.run(scene, out="runs/x")
    sim.run()
    sim.diagnostics["sep_core"]
    hybrid.build_stages(scene)              # the physics a scene runs, in step order
    rows = hybrid.sweep("data/scenes/orbit.toml", {"orbit.periastron": [2, 3, 3.9, 5],
                        "bh.mass": "5:50:4"}, out="runs/sweep")   # hybrid.sweep module
"""
from pathlib import Path as _Path

from hybrid.jitcache import clear_stale as _clear_stale

# before any kernel is loaded: numba's cache does not see edits to inlined helpers of other
# modules (hybrid.jitcache)
_clear_stale(_Path(__file__).resolve().parent)

from hybrid.scene import Scene, SceneError, load_scene  # noqa: E402
from hybrid.driver import Simulation, run  # noqa: E402
from hybrid.io.snapshot import read_snapshot as load_snapshot  # noqa: E402
from hybrid.pipeline import build_stages  # noqa: E402
from hybrid.units import get_units  # noqa: E402
from hybrid.sweep import sweep  # noqa: E402  (the function; the module: hybrid.sweep)

__version__ = "0.1.0"
__all__ = ["Scene", "SceneError", "Simulation", "run", "build_stages", "load_scene",
           "load_snapshot", "get_units", "sweep", "__version__"]

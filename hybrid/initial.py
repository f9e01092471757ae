"""Initial conditions: from a resolved scene to gas arrays and point masses.

``initial.kind`` picks the set-up: "encounter" (BH + star on the orbit of [orbit]), "star"
(an isolated star), and the test boxes of the SPH validation suite ("sod", "sedov", "evrard").
Each builder returns ``(gas, point_masses)``: a :class:`hybrid.state.GasState` or None, and a
dict of point-mass arrays (``masses, positions, velocities, kinds, softenings``) or None.
"""
from __future__ import annotations

import numpy as np

from hybrid.orbit import TwoBodyOrbit
from hybrid.scene import Scene, SceneError

__all__ = ["build_initial"]


def _points(masses, pos, vel, kinds, soft):
    return {"masses": np.asarray(masses, float), "positions": np.asarray(pos, float),
            "velocities": np.asarray(vel, float), "kinds": list(kinds),
            "softenings": np.asarray(soft, float)}


def build_initial(scene: Scene):
    """Gas state and point masses at t = 0 for a scene."""
    kind = scene.initial.kind
    builder = _BUILDERS.get(kind)
    if builder is None:
        raise SceneError("initial.kind", f"set-up {kind!r} is not available in this version")
    return builder(scene)


def _encounter(scene: Scene):
    orbit = TwoBodyOrbit.from_scene(scene)
    pos, vel = orbit.place()  # row 0: BH, row 1: star centre of mass
    if scene.star.point_mass:
        pts = _points([scene.bh.mass, scene.star.mass], pos, vel, ["bh", "star"],
                      [scene.bh.softening, 0.0])
        return None, pts
    raise SceneError("star.point_mass", "SPH stars are not available in this version yet; "
                     "set star.point_mass = true")


_BUILDERS = {"encounter": _encounter}

"""From a scene to its stage list: the physics a step runs, built once per run.

``build_stages(scene)`` returns the stage objects (hybrid.stage.Stage) the scene switches on,
in step order; a section that is absent builds no stage and costs nothing:

* ``sph.hydro`` (hybrid.sph.hydro): when the scene has SPH gas (a star that is not a point
  mass, or a test box);
* ``gravity.tree`` / ``gravity.direct`` (hybrid.gravity.self_gravity): with [gravity] and
  gravity.self_gravity = true;
* ``gravity.point_mass`` (hybrid.gravity.coupling): gas and point masses together;
* ``bh.sink`` (hybrid.bh.sink): with accretion.sink = true, the BH swallows gas;
* the accretion feedback on the BH (hybrid.bh): with [accretion] and a model other than
  "none";
* ``nbody.ias15`` (hybrid.nbody): when the scene has point masses (the BH, a point-mass
  star, a star's core).

The driver (hybrid.driver) loops over them; ``hybrid info`` prints them with their
references.
"""
from __future__ import annotations

from dataclasses import dataclass
from typing import Optional

from hybrid.bh import build_accretion_stages
from hybrid.gravity.coupling import PointMassCoupling
from hybrid.gravity.self_gravity import SelfGravity
from hybrid.nbody import IAS15
from hybrid.scene import GravityParams
from hybrid.sph.hydro import Hydro
from hybrid.stage import Stage
from hybrid.units import get_units

__all__ = ["Stages", "build_stages"]


@dataclass(frozen=True)
class Stages:
    """A scene's stages: ``all`` in step order, and the ones the Bridge needs by role
    (None when absent)."""

    all: tuple[Stage, ...]
    hydro: Optional[Hydro] = None
    gravity: Optional[SelfGravity] = None
    coupling: Optional[PointMassCoupling] = None
    sink: Optional[Stage] = None
    accretion: Optional[Stage] = None
    nbody: Optional[IAS15] = None

    @property
    def slow(self) -> tuple[Stage, ...]:
        return tuple(s for s in self.all if s.level == "slow")

    @property
    def fast(self) -> tuple[Stage, ...]:
        return tuple(s for s in self.all if s.level == "fast")

    @property
    def forces(self) -> tuple[Stage, ...]:
        """The stages that act on the gas (slow and fast), in step order."""
        return tuple(s for s in self.all if s.level in ("slow", "fast"))

    @property
    def limiters(self) -> tuple[Stage, ...]:
        """The stages with a step limit of their own (Stage.timesteps), beyond the hydro's
        and the point masses' proximity limits that the Bridge applies itself."""
        return tuple(s for s in self.forces if s is not self.hydro
                     and type(s).timesteps is not Stage.timesteps)

    def names(self) -> list[str]:
        return [s.name for s in self.all]

    def __iter__(self):
        return iter(self.all)


def build_stages(scene, units=None, box=None) -> Stages:
    """The stages ``scene`` switches on (module docstring). ``units``: its UnitSystem
    (default: from units.constants); ``box``: the periodic box of the initial conditions
    (default open; Hydro.set_box once they are built)."""
    units = get_units(scene.units.constants) if units is None else units
    hydro = gravity = coupling = nbody = None
    kinds = scene.point_mass_kinds
    if scene.has_gas:
        self_gravity = scene.gravity is not None and scene.gravity.self_gravity
        average = bool(kinds) and (scene.gravity or GravityParams()).point_mass_softening \
            == "average"
        hydro = Hydro(scene.sph, scene.eos, units, box, self_gravity=self_gravity,
                      point_mass_zeta=average)
        if self_gravity:
            gravity = SelfGravity(scene.gravity or GravityParams(), hydro.kid, hydro)
        if kinds:
            coupling = PointMassCoupling(hydro.kid, average=average)
    sink = accretion = None
    if hydro is not None:
        sink, accretion = build_accretion_stages(scene, units, hydro, gravity is not None,
                                                 coupling is not None and coupling.average)
    if kinds:
        nbody = IAS15(kinds)
    stages = tuple(s for s in (hydro, gravity, coupling, sink, accretion, nbody)
                   if s is not None)
    return Stages(stages, hydro=hydro, gravity=gravity, coupling=coupling, sink=sink,
                  accretion=accretion, nbody=nbody)

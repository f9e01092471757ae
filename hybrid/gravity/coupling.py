"""The gas <-> point-mass stage: the Bridge's coupling forces (Fujii et al. 2007, PASJ 59,
1095), evaluated after every coupling substep (the fast level of hybrid.bridge).

``compute`` puts the point masses' pull on the gas in ``acc`` (kept apart from the slow
forces in gas.acc, so it gets its own substeps) and keeps ``pm_acc`` (the gas's pull on each
point mass, handed to REBOUND as velocity kicks), ``pot`` (the point masses' potential at
each gas particle) and ``energy_c`` (the coupling energy sum_i m_i pot_i) at the same
positions; ``kick`` applies both. The forces are those of hybrid.gravity.point_mass: each
point mass acts as a mass spread by the SPH kernel with its softening length as h, and the
gas pulls back with equal and opposite pair forces (momentum conserved to round-off).
"""
from __future__ import annotations

import numpy as np

from hybrid.gravity.point_mass import (point_mass_forces, point_mass_timesteps,
                                       starsmasher_timesteps)
from hybrid.stage import Stage

__all__ = ["PointMassCoupling"]


class PointMassCoupling(Stage):
    """Softened gas <-> point-mass gravity, both ways."""

    name = "gravity.point_mass"
    level = "fast"
    # the point masses' pull on each gas particle, and their potential there, at the last
    # compute (the potential marks the remnant's centre in the diagnostics)
    ARRAYS = ("acc", "pot")
    # the gas's pull on each point mass (the next step's first kick of the point masses),
    # and the coupling energy of the last compute: kept so that a run resumed from its
    # checkpoint measures (Simulation.measure) what it measured when it stopped
    SCALARS = ("pm_acc", "energy_c")

    def __init__(self, kid: int, average: bool = False):
        self.kid = int(kid)
        # gravity.point_mass_softening = "average": StarSmasher's 1/2 [F(r, eps) + F(r, h_i)]
        self.average = bool(average)
        self.acc = None
        self.pm_acc = None
        self.pot = None
        self.energy_c = 0.0

    def describe(self) -> str:
        return "softened gas <-> point-mass forces, Bridge kicks"

    def references(self) -> tuple[str, ...]:
        return ("Fujii et al. 2007, PASJ 59, 1095 (Bridge)",
                "Price & Monaghan 2007, MNRAS 374, 1347 (kernel softening)")

    def compute(self, gas, points) -> None:
        if self.acc is None or self.acc.shape != (gas.n, 3):
            self.acc = np.zeros((gas.n, 3))
        else:
            self.acc[:] = 0.0
        self.pm_acc, self.pot, self.energy_c = point_mass_forces(
            gas.pos, gas.mass, points.positions(), points.masses(), points.softenings,
            self.kid, self.acc, h=gas.h if self.average else None)

    def kick(self, gas, points, dt: float) -> None:
        """The gas with the point masses' pull, and the point masses (through REBOUND) with
        the gas's, over dt."""
        gas.vel += dt * self.acc
        points.kick(dt * self.pm_acc)

    def energy(self, gas, points) -> float:
        """The coupling energy E_c = sum_i m_i phi_pm(x_i) of the last compute."""
        return self.energy_c

    def starsmasher_timesteps(self, gas, points, acc, cn5, cn6, cn7) -> np.ndarray:
        """StarSmasher's compact-object limit per gas particle (hybrid.gravity.point_mass.
        starsmasher_timesteps): ``acc`` the gas's total acceleration; each point mass's is
        the gas's pull (the last compute) plus the other point masses' (unsoftened, as
        REBOUND has them)."""
        x, m = points.positions(), points.masses()
        pm_acc = np.array(self.pm_acc, dtype=np.float64)
        for k in range(len(m)):
            d = x - x[k]
            r = np.sqrt((d * d).sum(axis=1))
            r[k] = np.inf
            pm_acc[k] += (m[:, None] * d / r[:, None] ** 3).sum(axis=0)
        return starsmasher_timesteps(gas.pos, gas.vel, acc, x, points.velocities(), pm_acc,
                                     points.softenings, cn5, cn6, cn7)

    def proximity_timesteps(self, gas, points) -> np.ndarray:
        """The proximity limit of each gas particle (before the Courant factor):
        min over the point masses of r / v and sqrt(r / a) (hybrid.gravity.point_mass)."""
        return point_mass_timesteps(gas.pos, gas.vel, points.positions(), points.velocities(),
                                    points.masses(), points.softenings, self.kid)

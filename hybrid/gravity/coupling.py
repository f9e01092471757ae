"""The gas <-> point-mass stage: the Bridge's coupling forces (Fujii et al. 2007, PASJ 59,
1095), evaluated after every coupling substep (the fast level of hybrid.bridge).

``compute`` puts the point masses' pull on the gas in ``acc`` (kept apart from the slow
forces in gas.acc, so it gets its own substeps) and keeps ``pm_acc`` (the gas's pull on each
point mass, handed to REBOUND as velocity kicks), ``pot`` (the point masses' potential at
each gas particle) and ``energy_c`` (the coupling energy sum_i m_i pot_i) at the same
positions; ``kick`` applies both. The forces are those of hybrid.gravity.point_mass: each
point mass acts as a mass spread by the SPH kernel with its softening length as h, and the
gas pulls back with equal and opposite pair forces (momentum conserved to round-off).

With StarSmasher's averaged softening (gravity.point_mass_softening = "average") the force
depends on each gas particle's h as well, and h is brought up to date only by the slow
forces' density pass. Over a step the fast part is the coupling with every h held at its
value when the step began, E_c(x; h_ref) (a function of the positions alone, as r-RESPA's
fast potential must be: Tuckerman et al. 1992), and the rest, E_c(x; h) - E_c(x; h_ref), is
slow: its force at the step's end, the coupling's change from h_ref to the new h (the
grad-h term is in zeta, which the hydro carries), is handed to the closing kick both ways
by ``closing_forces``, which then rebases the fast part on the new h. With one global step
this is the plain KDK of the full force at the current h: max |dE/E| 1.42e-4 / 3.6e-5 /
1.06e-5 at sph.courant 0.3 / 0.15 / 0.075 on tests/unit/test_point_mass.py's BH-inside case
(2026-12-22), against 3.6e-4 / 1.1e-4 / 3.3e-5 when the coupling read h drifted by div v on
the substeps. With the fast/slow split, every particle whose kernel may reach a point mass
during the step is fast (``must_be_fast``), so its grad-h term follows the point mass's
motion on the substeps, and its part of the coupling follows the h its density gives it
on each substep (``density_summed``): 1.98e-5 / 2.9e-6 / 4.6e-7 (with the step's h
throughout, 1.9e-4 / 4.8e-5 / 1.2e-5; first order, 2.3e-3 / 1.2e-3 / 5.9e-4, while such
particles could be slow).
"""
from __future__ import annotations

import numpy as np

from hybrid.gravity.point_mass import (point_mass_forces, point_mass_timesteps,
                                       rebase_point_mass_forces, starsmasher_timesteps)
from hybrid.stage import Stage

__all__ = ["PointMassCoupling"]


class PointMassCoupling(Stage):
    """Softened gas <-> point-mass gravity, both ways."""

    name = "gravity.point_mass"
    level = "fast"
    # the point masses' pull on each gas particle, and their potential there, at the last
    # compute (the potential marks the remnant's centre in the diagnostics)
    ARRAYS = ("acc", "pot", "h_ref")
    # the gas's pull on each point mass (the next step's first kick of the point masses),
    # and the coupling energy of the last compute: kept so that a run resumed from its
    # checkpoint measures (Simulation.measure) what it measured when it stopped
    SCALARS = ("pm_acc", "energy_c")

    def __init__(self, kid: int, average: bool = False):
        self.kid = int(kid)
        # gravity.point_mass_softening = "average": StarSmasher's 1/2 [F(r, eps) + F(r, h_i)]
        self.average = bool(average)
        # with the averaged softening: the h the fast part uses over the step (each
        # particle's h when the step began; module docstring)
        self.h_ref = None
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
            self.kid, self.acc, h=self._h(gas) if self.average else None)

    def _h(self, gas) -> np.ndarray:
        """The smoothing lengths the averaged softening uses: the step's h_ref (taken at
        the first compute, or one that no longer fits the gas, from gas.h)."""
        if self.h_ref is None or self.h_ref.shape != gas.h.shape:
            self.h_ref = gas.h.copy()
        return self.h_ref

    def closing_forces(self, gas, points):
        """At the closing full evaluation of a step (the slow forces just gave every h its
        new value): the slow part of the averaged softening's coupling, its force at the new
        h less its force at the step's h_ref, as (gas acc (N, 3), point-mass acc (n_pm, 3))
        for the closing slow kick (equal and opposite pair forces: momentum exact); then the
        fast part is rebased on the new h and computed again (the next step's first kick,
        and the energy of the new state). None without the averaged softening (nothing of
        the coupling is slow)."""
        if not self.average:
            return None
        x, m, eps = points.positions(), points.masses(), points.softenings
        acc_new = np.zeros((gas.n, 3))
        pm_new, _, _ = point_mass_forces(gas.pos, gas.mass, x, m, eps, self.kid, acc_new,
                                         h=gas.h)
        acc_new -= self.acc
        pm_new -= self.pm_acc
        self.rebase(gas)
        self.compute(gas, points)
        return acc_new, pm_new

    def must_be_fast(self, gas, points, dt: float):
        """(N,) bool: the particles the split must make fast for a step of dt, or None.
        With the averaged softening, each particle whose kernel may reach a point mass
        during the step (|x_i - x_k| - |v_i - v_k| dt < 2 h_i): its force and its grad-h
        term in zeta then depend on its distance to the point mass, which changes on the
        substeps' time scale, so its pairs and density must be evaluated there. Left slow,
        such particles made the split's energy error first order in the step (module
        docstring)."""
        if not self.average:
            return None
        x, v = points.positions(), points.velocities()
        need = np.zeros(gas.n, np.bool_)
        for k in range(len(x)):
            d = gas.pos - x[k]
            w = gas.vel - v[k]
            reach = np.sqrt(np.einsum("ij,ij->i", d, d)) - dt * np.sqrt(
                np.einsum("ij,ij->i", w, w))
            need |= reach < 2.0 * gas.h
        return need

    def rebase(self, gas) -> None:
        """With the averaged softening, take each particle's current h as the fast part's
        (at a synchronised state whose slow forces were just evaluated, before the fast
        ones)."""
        if self.average:
            self.h_ref = gas.h.copy()

    def density_summed(self, gas, points, idx) -> None:
        """On a substep, the Bridge summed the density of the fast particles ``idx`` again:
        with the averaged softening their part of the coupling follows their new h (their
        grad-h term, in zeta, is on the substeps too), so compute the coupling again."""
        if self.average and idx.size:
            # only their terms change (the positions are those of the substep's compute):
            # O(len(idx)) instead of the whole sum again (the same to round-off)
            h_ref = self._h(gas)
            h_old = h_ref[idx]
            h_ref[idx] = gas.h[idx]
            pm_acc = np.array(self.pm_acc, dtype=np.float64)
            self.energy_c += rebase_point_mass_forces(
                gas.pos, gas.mass, h_old, gas.h, idx, points.positions(), points.masses(),
                points.softenings, self.kid, self.acc, self.pot, pm_acc)
            self.pm_acc = pm_acc

    def kick(self, gas, points, dt: float) -> None:
        """The gas with the point masses' pull, and the point masses (through REBOUND) with
        the gas's, over dt."""
        gas.vel += dt * self.acc
        points.kick(dt * self.pm_acc)

    def energy(self, gas, points) -> float:
        """The coupling energy E_c = sum_i m_i phi_pm(x_i) of the last compute."""
        return self.energy_c

    def starsmasher_timesteps(self, gas, points, acc, cn5, cn6, cn7,
                              dynamical: bool = False) -> np.ndarray:
        """StarSmasher's compact-object limit per gas particle (hybrid.gravity.point_mass.
        starsmasher_timesteps; with ``dynamical`` also <= cn6 (r^3 / G M)^(1/2)): ``acc`` the
        gas's total acceleration; each point mass's is the gas's pull (the last compute)
        plus the other point masses' (unsoftened, as REBOUND has them)."""
        x, m = points.positions(), points.masses()
        pm_acc = np.array(self.pm_acc, dtype=np.float64)
        for k in range(len(m)):
            d = x - x[k]
            r = np.sqrt((d * d).sum(axis=1))
            r[k] = np.inf
            pm_acc[k] += (m[:, None] * d / r[:, None] ** 3).sum(axis=0)
        return starsmasher_timesteps(gas.pos, gas.vel, acc, x, points.velocities(), pm_acc,
                                     points.softenings, cn5, cn6, cn7, pm_mass=m,
                                     dynamical=dynamical)

    def proximity_timesteps(self, gas, points) -> np.ndarray:
        """The proximity limit of each gas particle (before the Courant factor):
        min over the point masses of r / v and sqrt(r / a) (hybrid.gravity.point_mass)."""
        return point_mass_timesteps(gas.pos, gas.vel, points.positions(), points.velocities(),
                                    points.masses(), points.softenings, self.kid)

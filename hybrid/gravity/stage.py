"""The self-gravity stage: adds kernel-softened gas self-gravity to the gas accelerations.

Built once per Simulation from the scene's [gravity] section. ``compute`` reuses the tree that
the density pass built on the same positions (one tree serves SPH and gravity).
"""
from __future__ import annotations

import numpy as np

from hybrid.gravity.direct import direct_gravity
from hybrid.gravity.tree import tree_gravity

__all__ = ["SelfGravity"]


class SelfGravity:
    """Gas self-gravity: ``compute(gas, tree)`` adds to gas.acc and fills gas.pot."""

    def __init__(self, params, kid: int):
        self.p = params
        self.kid = int(kid)

    def compute(self, gas, tree, pairs=None) -> None:
        """``pairs``: the SPH pair lists of the same state (Hydro.pair_lists), with which the
        tree walk is that of point masses and the softening is added over the pairs
        (hybrid.gravity.tree.tree_gravity)."""
        if self.p.method == "direct" or tree is None:
            acc, pot = direct_gravity(gas.pos, gas.mass, gas.h, self.kid)
        else:
            relative = self.p.opening == "relative"
            if relative and not gas.g_ref.any():
                # no |a| of an earlier pass yet (a run's first pass): take it from a pass by
                # angle, once (a particle with 0, e.g. one added since, has its leaf's sums
                # done directly for a pass, not a pass by angle for all). Every pass of a
                # run is then relative, so the potential energy's error does not change its
                # character after the first step (it jumped by ~1e-5 of E, geometric to
                # relative, in the energy diagnostic of the thesis run's t = 90 state)
                a0, _ = tree_gravity(tree, gas.pos, gas.mass, gas.h, self.kid,
                                     float(self.p.theta), bool(self.p.quadrupole),
                                     pairs=pairs)
                gas.g_ref = np.sqrt(np.einsum("ij,ij->i", a0, a0))
            # the relative criterion compares with each particle's |a| of the last pass
            acc, pot = tree_gravity(tree, gas.pos, gas.mass, gas.h, self.kid,
                                    float(self.p.theta), bool(self.p.quadrupole),
                                    alpha=float(self.p.alpha) if relative else 0.0,
                                    a_ref=gas.g_ref if relative else None, pairs=pairs)
        gas.g_ref = np.sqrt(np.einsum("ij,ij->i", acc, acc))
        if self.p.method == "tree" and self.p.zero_net_force:
            # The tree's forces are not pairwise antisymmetric, so their mass-weighted sum
            # (zero for exact gravity) is the walk's error, ~1e-4 of sum m |a| per step; it
            # would make the star drift. Removing the mean acceleration is the smallest
            # change that restores sum m a = 0: momentum is then conserved to round-off.
            acc -= (gas.mass @ acc) / gas.mass.sum()
        gas.acc += acc
        gas.pot = pot

    def subset(self, gas, members, tree, acc) -> None:
        """Add the fast part of the self-gravity of ``members`` to acc: every pair with a
        member i within 2 R_i (R_i = gas.r_switch[i]), switched smoothly from 1 at R to 0 at
        2R (hybrid.gravity.near), both sides. ``tree`` must bound the current positions."""
        from hybrid.gravity.near import subset_near_gravity

        subset_near_gravity(tree, members, gas.r_switch, gas.pos, gas.mass, gas.h, self.kid,
                            acc)

    def energy(self, gas, tree=None, pairs=None) -> float:
        """E_pot = 1/2 sum_i m_i phi_i, from the potential of the last pass (gas.pot).

        With gravity.opening = "relative" and ``tree`` (built or refitted on the current
        positions; ``pairs`` as for ``compute``), phi comes from a pass by the angle
        gravity.theta at the same state instead: the relative criterion bounds each node's
        force error against alpha |a|, not its potential error, so far nodes (small forces,
        large potentials) are accepted early and its E_pot is ~5x less accurate than the
        geometric pass's (2.2e-5 against 4.7e-6 of E on the thesis star; in the disrupted
        phase its error grew 1.3e-4 -> 4.5e-4 of E in one t_unit while the energy summed
        directly changed by 4e-5, docs/scenes.md). The energy diagnostic would show that
        error as drift; one extra walk per diagnostics row makes it as trustworthy as
        with the geometric criterion."""
        pot = gas.pot
        if self.p.method == "tree" and self.p.opening == "relative" and tree is not None:
            _, pot = tree_gravity(tree, gas.pos, gas.mass, gas.h, self.kid,
                                  float(self.p.theta), bool(self.p.quadrupole), pairs=pairs)
        return float(0.5 * np.sum(gas.mass * pot))


class PointMassCoupling:
    """Gas <-> point-mass gravity (the Bridge's coupling kicks; hybrid.gravity.point_mass).

    ``compute(gas, pm_pos, pm_mass, pm_soft)`` puts the point masses' pull in gas.acc_pm (the
    Bridge's fast force, kept apart from the hydro and self-gravity in gas.acc so the driver
    can give it its own substeps) and keeps ``pm_acc`` (the gas's pull on each point mass, to
    be handed to REBOUND as kicks), ``pot`` (the point masses' potential at each gas particle)
    and ``energy`` (the coupling energy sum_i m_i pot_i) for the same positions.
    """

    def __init__(self, kid: int):
        self.kid = int(kid)
        self.pm_acc = None
        self.pot = None
        self.energy = 0.0

    def compute(self, gas, pm_pos, pm_mass, pm_soft) -> None:
        from hybrid.gravity.point_mass import point_mass_forces

        gas.acc_pm[:] = 0.0
        self.pm_acc, self.pot, self.energy = point_mass_forces(
            gas.pos, gas.mass, pm_pos, pm_mass, pm_soft, self.kid, gas.acc_pm)

    def timestep(self, gas, pm_pos, pm_vel, pm_mass, pm_soft) -> float:
        """The proximity limit (before the Courant factor)."""
        return float(self.timesteps(gas, pm_pos, pm_vel, pm_mass, pm_soft).min())

    def timesteps(self, gas, pm_pos, pm_vel, pm_mass, pm_soft) -> np.ndarray:
        """The proximity limit of each gas particle (before the Courant factor)."""
        from hybrid.gravity.point_mass import point_mass_timesteps

        return point_mass_timesteps(gas.pos, gas.vel, pm_pos, pm_vel, pm_mass, pm_soft,
                                    self.kid)

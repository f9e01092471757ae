"""The self-gravity stage: kernel-softened gas self-gravity, added to the gas accelerations.

Built once per run from the scene's [gravity] section (hybrid.pipeline). With the Barnes-Hut
tree (gravity.method = "tree", hybrid.gravity.tree) it walks the tree that the hydro's density
pass built on the same positions and takes the softening of the close pairs from that pass's
neighbour lists (one neighbour search for SPH and gravity); "direct" sums every pair
(hybrid.gravity.direct, the reference). Its fast part for the Bridge's fast particles is the
switched near field of hybrid.gravity.near.
"""
from __future__ import annotations

import numpy as np

from hybrid.gravity.direct import direct_gravity, removal_change
from hybrid.gravity.near import subset_near_gravity
from hybrid.gravity.tree import tree_gravity
from hybrid.stage import Stage

__all__ = ["SelfGravity"]


class SelfGravity(Stage):
    """Gas self-gravity: ``compute`` adds to gas.acc and fills gas.pot.

    Parameters
    ----------
    params : the scene's [gravity] section (hybrid.scene.GravityParams)
    kid : kernel id of the softening (hybrid.kernels.KERNEL_IDS)
    hydro : the hydro stage whose tree and pair lists of the same state the walk uses
    """

    level = "slow"
    # |a| of the last pass at each particle: the relative opening criterion's reference
    ARRAYS = ("g_ref",)

    def __init__(self, params, kid: int, hydro):
        self.p = params
        self.kid = int(kid)
        self.hydro = hydro
        self.g_ref = None
        self._removed = None
        self.name = "gravity.tree" if params.method == "tree" else "gravity.direct"

    def describe(self) -> str:
        g = self.p
        if g.method == "direct":
            return "direct summation, kernel-softened"
        mac = (f"relative opening alpha={g.alpha:g} within theta={g.theta:g}"
               if g.opening == "relative" else f"theta={g.theta:g}")
        return (f"Barnes-Hut tree, {mac}, " + ("quadrupole" if g.quadrupole else "monopole")
                + ", kernel-softened")

    def references(self) -> tuple[str, ...]:
        refs = ["Price & Monaghan 2007, MNRAS 374, 1347 (kernel softening, eqs. 13, 26-27)"]
        if self.p.method == "tree":
            refs.insert(0, "Barnes & Hut 1986, Nature 324, 446")
            if self.p.opening == "relative":
                refs.append("Springel 2005, MNRAS 364, 1105 (relative opening, eq. 18)")
        return tuple(refs)

    def compute(self, gas, points=None) -> None:
        tree, pairs = self.hydro.tree, self.hydro.pair_lists()
        if self.g_ref is None or self.g_ref.shape[0] != gas.n:
            self.g_ref = np.zeros(gas.n)
        if self.p.method == "direct" or tree is None:
            acc, pot = direct_gravity(gas.pos, gas.mass, gas.h, self.kid)
        else:
            relative = self.p.opening == "relative"
            if relative and not self.g_ref.any():
                # no |a| of an earlier pass yet (a run's first pass): take it from a pass by
                # angle, once (a particle with 0, e.g. one added since, has its leaf's sums
                # done directly for a pass, not a pass by angle for all). Every pass of a
                # run is then relative, so the potential energy's error does not change its
                # character after the first step (it jumped by ~1e-5 of E, geometric to
                # relative, in the energy diagnostic of the thesis run's t = 90 state)
                a0, _ = tree_gravity(tree, gas.pos, gas.mass, gas.h, self.kid,
                                     float(self.p.theta), bool(self.p.quadrupole),
                                     pairs=pairs)
                self.g_ref = np.sqrt(np.einsum("ij,ij->i", a0, a0))
            # the relative criterion compares with each particle's |a| of the last pass
            acc, pot = tree_gravity(tree, gas.pos, gas.mass, gas.h, self.kid,
                                    float(self.p.theta), bool(self.p.quadrupole),
                                    alpha=float(self.p.alpha) if relative else 0.0,
                                    a_ref=self.g_ref if relative else None, pairs=pairs)
        self.g_ref = np.sqrt(np.einsum("ij,ij->i", acc, acc))
        if self.p.method == "tree" and self.p.zero_net_force:
            # The tree's forces are not pairwise antisymmetric, so their mass-weighted sum
            # (zero for exact gravity) is the walk's error, ~1e-4 of sum m |a| per step; it
            # would make the star drift. Removing the mean acceleration is the smallest
            # change that restores sum m a = 0: momentum is then conserved to round-off.
            acc -= (gas.mass @ acc) / gas.mass.sum()
        gas.acc += acc
        gas.pot = pot

    def subset(self, gas, points, split, acc, du, update: bool = True) -> None:
        """Add the fast part of the self-gravity of the Bridge's members of a level to acc:
        every pair with a member i within 2 R_i (R_i = split.r_switch[i]) and no particle of
        a faster level (split.exclude), switched smoothly from 1 at R to 0 at 2R
        (hybrid.gravity.near), both sides, on the hydro's tree (which bounds the current
        positions: the hydro's own subset, called first, refits it)."""
        members = split.members
        if members.size:
            subset_near_gravity(self.hydro.tree, members, split.r_switch, gas.pos, gas.mass,
                                gas.h, self.kid, acc, exclude=split.exclude)

    # a sink's swallow is applied to the forces of the last pass (hybrid.driver)
    LOCAL_REMOVAL = True

    def before_removal(self, gas, points, gone, near) -> None:
        """Keep what after_removal needs of the state before the particles ``gone`` leave:
        their positions, masses and h, and every particle's h."""
        gone = np.asarray(gone, np.int64)
        self._removed = (gas.pos[gone].copy(), gas.mass[gone].copy(), gas.h[gone].copy(),
                         gas.h.copy())

    def after_removal(self, gas, points, near, keep) -> None:
        """Take the gone particles' pull out of gas.acc and gas.pot, and the change of the
        pairs of ``near`` (whose h the hydro's after_removal solved anew), exactly
        (hybrid.gravity.direct.removal_change): with the tree, the forces then differ from
        a new walk by the walk's error on the gone particles' pull alone, and the net
        force is removed as after a walk."""
        g_pos, g_mass, g_h, h_all = self._removed
        self._removed = None
        # the changed pairs found on the hydro's tree of the gas left (its after_removal
        # ran first): O(n_changed N_ngb) instead of O(N n_changed)
        removal_change(gas.pos, gas.mass, h_all[keep], gas.h, near, g_pos, g_mass, g_h,
                       self.kid, gas.acc, gas.pot,
                       tree=self.hydro.current_tree(gas) if self.hydro is not None else None)
        if self.p.method == "tree" and self.p.zero_net_force:
            # the other slow forces are pair sums: their net is zero to round-off
            gas.acc -= (gas.mass @ gas.acc) / gas.mass.sum()

    def energy(self, gas, points=None) -> float:
        """E_pot = 1/2 sum_i m_i phi_i at the current state, for the energy diagnostic.

        With the tree, phi comes from an extra walk by the angle gravity.energy_theta (on
        the hydro's tree and pair lists of these positions) when that is below
        gravity.theta, or whenever gravity.opening = "relative" (by energy_theta, or theta
        if energy_theta = 0): the step's own potential at theta 0.5 is off by ~3e-5 of
        E_pot on the thesis star, and that error changes as the star deforms, which the
        diagnostic shows as energy drift that the dynamics does not have. On the thesis
        encounter at N = 1000 (t = 0..8) max - min of e_tot was 7.9e-5 of |E0| with the step's
        potential and 4.9e-5 with this walk at theta 0.5, Courant 0.3, and 1.2e-5 against
        4.7e-6 at theta 0.3, Courant 0.15 (`python benchmarks/accuracy/energy_floor.py --set
        sph.courant=C [--set gravity.theta=0.3] [--set gravity.energy_theta=0]`, 2026-12-17
        at 8a932dc; docs/log/2026-12-17-energy-floor.md).
        The relative criterion bounds each node's force error against alpha |a|, not its
        potential error, so its own E_pot is ~5x less accurate than the geometric pass's
        (2.2e-5 against 4.7e-6 of E on the thesis star; docs/log/2026-12-14-scenes.md).
        Otherwise (direct summation, or energy_theta = 0 or >= theta) the last pass's."""
        tree = self.hydro.tree
        if self.p.method == "tree" and tree is not None:
            theta_e = float(self.p.energy_theta)
            relative = self.p.opening == "relative"
            if relative and theta_e == 0.0:
                theta_e = float(self.p.theta)
            if relative or 0.0 < theta_e < float(self.p.theta):
                _, pot = tree_gravity(tree, gas.pos, gas.mass, gas.h, self.kid, theta_e,
                                      bool(self.p.quadrupole), pairs=self.hydro.pair_lists())
                return float(0.5 * np.sum(gas.mass * pot))
        return self.last_pass_energy(gas)

    @staticmethod
    def last_pass_energy(gas) -> float:
        """1/2 sum_i m_i phi_i with the potential of the last pass, whatever its criterion
        (enough for a relaxation's stopping test)."""
        return float(0.5 * np.sum(gas.mass * gas.pot))

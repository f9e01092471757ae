"""The step size and the fast/slow split of the Bridge (r-RESPA; hybrid.driver orders the
step that uses them).

The driver's step is a Bridge kick-drift-kick (Fujii et al. 2007, PASJ 59, 1095) in which
the gas <-> point-mass forces take their own substeps (r-RESPA: Tuckerman, Berne & Martyna
1992, J. Chem. Phys. 97, 1990). Gas that falls deep into a point mass's well needs steps far
shorter than the rest of the star, so the particles with the shortest limits are made
*fast*: their hydro pairs (both sides) and the near field of their self-gravity move from
the slow forces (kicked once per step) onto the coupling substeps. This module decides, after
every full force evaluation, how long the next step and its substeps are and which particles
are fast (``Bridge.split``), and does the bookkeeping of the fast part on the substeps
(``substep``, ``close``).

Every part is a sum of equal and opposite pair forces, so momentum is conserved to
round-off; each level is a symmetric kick-drift-kick, so the scheme is second order
(tests/validation/test_bridge_order.py); a star far from every point mass has no fast
particles and runs exactly as with one global step.

Keys: the [timestep] section (hybrid.scene.TimestepParams): proximity_factor, subcycle,
subcycle_fraction, substep_factor; they act on every point mass, the BH and a star's core
alike. timestep.sph and proximity = "starsmasher" (with cn1-cn7) replace the gas's own
limits and the proximity limits by StarSmasher's (tstep.f; hybrid.sph.timestep and
hybrid.gravity.point_mass.starsmasher_timesteps).
"""
from __future__ import annotations

from dataclasses import dataclass
from typing import Optional

import numpy as np

__all__ = ["Bridge", "SplitState", "FAST_COST"]

# One fast particle's substep (its pair sums, both sides, its density and its near-field
# self-gravity) costs about this many particle updates of a full force pass: measured 33 vs
# 40 us per particle (thesis scene, N = 1e4, t = 60 state, 2 threads). Used to choose how
# many particles are fast (Bridge.split).
FAST_COST = 0.8


@dataclass
class SplitState:
    """The split chosen at the end of the last step (what the next step runs with).

    fast (N,) bool: the fast particles; acc_fast (N, 3), du_fast (N,): the part of the slow
    stages' forces that involves them (both sides of their pairs; the Bridge took it out of
    gas.acc, gas.du); r_switch (N,): a fast particle's self-gravity switching radius (0 for
    the others); dt_next, dt_sub_next: the next step and its substep."""

    fast: np.ndarray
    acc_fast: np.ndarray
    du_fast: np.ndarray
    r_switch: np.ndarray
    dt_next: float = 0.0
    dt_sub_next: float = 0.0

    ARRAYS = ("fast", "acc_fast", "du_fast", "r_switch")

    @classmethod
    def empty(cls, n: int) -> "SplitState":
        return cls(np.zeros(n, np.bool_), np.zeros((n, 3)), np.zeros(n), np.zeros(n))

    @property
    def members(self) -> np.ndarray:
        """Indices of the fast particles."""
        return np.flatnonzero(self.fast)

    def reorder(self, order: np.ndarray) -> None:
        for name in self.ARRAYS:
            setattr(self, name, np.ascontiguousarray(getattr(self, name)[order]))


class Bridge:
    """Step choice and fast/slow split for one run.

    Parameters
    ----------
    params : the scene's [timestep] section (hybrid.scene.TimestepParams)
    hydro : the hydro stage (hybrid.sph.hydro.Hydro): SPH limits, the members' pairs
    gravity : the self-gravity stage or None: the members' near field
    coupling : the gas <-> point-mass stage or None (then nothing is ever fast)
    limiters : other stages whose ``timesteps`` limit the particles' steps (the accretion
        feedback's heating limit)
    """

    def __init__(self, params, hydro, gravity=None, coupling=None, limiters=()):
        self.p = params
        self.hydro = hydro
        self.gravity = gravity
        self.coupling = coupling
        # further stages with a per-particle step limit of their own (Stage.timesteps)
        self.limiters = tuple(limiters)
        # the stages whose forces the fast particles' pairs are split off from, in step order
        self.split_stages = tuple(s for s in (hydro, gravity) if s is not None)
        self.state: Optional[SplitState] = None
        # set at the start of each step (begin_step)
        self._members = np.empty(0, np.int64)
        self._nbrs = None
        self._rho0 = self._h0 = None

    def describe(self) -> str:
        p = self.p
        if p.sph == "starsmasher":
            limits = (f"StarSmasher's SPH limits 1/(1/dt1+1/dt2+1/dt3+1/dt4), cn1 = {p.cn1:g}, "
                      f"cn2 = {p.cn2:g}, cn3 = {p.cn3:g}, cn4 = {p.cn4:g} (tstep.f)")
        else:
            limits = f"Courant, force and du/dt limits, C = {self.hydro.p.courant:g}"
        for stage in self.limiters:
            if stage.TIMESTEP_DOC:
                limits += f"; {stage.TIMESTEP_DOC}"
        if self.coupling is None:
            return limits
        if p.proximity == "starsmasher":
            limits += (f"; StarSmasher's compact-object limit 1/(v/(cn5 r) + sqrt(a/r)/cn6), "
                       f"r^2 = d^2 + cn7 eps^2, cn5 = {p.cn5:g}, cn6 = {p.cn6:g}, "
                       f"cn7 = {p.cn7:g} (tstep.f)")
        else:
            limits += (f"; point-mass proximity r/v, sqrt(r/a) x {p.proximity_factor:g} "
                       "(StarSmasher dt5, dt6)")
        if p.subcycle:
            limits += (f"; the coupling, and the hydro pairs and near-field self-gravity of up "
                       f"to the fastest {p.subcycle_fraction:g} of the gas, take substeps "
                       f"(proximity limits x {p.substep_factor:g}; r-RESPA, Tuckerman et al. "
                       "1992)")
        return limits

    # -- per-particle arrays ----------------------------------------------------------------
    def reorder(self, order: np.ndarray) -> None:
        """The gas was permuted by ``order``, or reduced to it (a sink swallowed the rest,
        mid-step): the split's arrays follow, and the step's members and their neighbours
        are renumbered (the swallowed ones dropped)."""
        if self.state is not None:
            n_old = self.state.fast.shape[0]
            self.state.reorder(order)
            has_nbrs = self._nbrs is not None and self._nbrs.size
            if not (self._members.size or has_nbrs):
                return  # nothing to renumber (no split this step): no N-long map
            new = np.full(n_old, -1, np.int64)
            new[order] = np.arange(len(order))
            if self._members.size:
                m = new[self._members]
                self._members = m[m >= 0]
            if has_nbrs:
                nb = new[self._nbrs]
                kept = nb >= 0
                self._nbrs, self._rho0, self._h0 = nb[kept], self._rho0[kept], self._h0[kept]

    def arrays(self) -> dict[str, np.ndarray]:
        """The split's per-particle arrays."""
        if self.state is None:
            return {}
        return {k: getattr(self.state, k) for k in SplitState.ARRAYS}

    def saved(self) -> dict:
        """What a checkpoint keeps of the split: its arrays and the next step and substep
        (the rest, the step's members and their neighbours, follows from them at the
        step's start)."""
        sp = self.state
        return dict(self.arrays(), dt_next=np.float64(sp.dt_next),
                    dt_sub_next=np.float64(sp.dt_sub_next))

    def restore(self, saved: dict) -> None:
        """The split of ``saved`` (read from a checkpoint)."""
        self.state = SplitState(**{k: np.array(saved[k]) for k in SplitState.ARRAYS},
                                dt_next=float(saved["dt_next"]),
                                dt_sub_next=float(saved["dt_sub_next"]))

    # -- the split --------------------------------------------------------------------------
    def split(self, gas, points) -> None:
        """Choose the next step, its substep and the fast particles, and split the forces.

        Called right after a full force evaluation (gas.acc, gas.du hold all the hydro and
        self-gravity). Each particle's limit d_i is the smallest of its SPH limits (Courant,
        force with the point masses' pull included, du/dt; Hydro.particle_timesteps, or
        StarSmasher's harmonic sum with timestep.sph = "starsmasher") and,
        with point masses, its proximity limits (r / v, sqrt(r / a) to each; StarSmasher's
        dt5, dt6) x sph.courant x timestep.proximity_factor. With timestep.subcycle the
        particles with the k shortest limits are fast: the step is the (k+1)-th shortest
        limit and the fast particles' hydro pairs (both sides) and the near field of their
        self-gravity (within r_switch, hybrid.gravity.near) move from gas.acc, gas.du into
        acc_fast, du_fast and take substeps d_sub with the coupling: the shortest limit,
        with the proximity limits x timestep.substep_factor. k (at most
        timestep.subcycle_fraction N) minimises the estimated work per unit time,
        N / d_(k) + FAST_COST k / d_sub, against N / d_sub for k = 0 (one global step of
        d_sub: the gas deep in a well keeps the substeps' limit), among the k whose step is
        at least twice d_sub. Without timestep.subcycle or point masses the step is the
        shortest limit and nothing is fast, and a star far from any point mass (no
        proximity limit among the shortest) runs exactly as with one global step."""
        p, n = self.p, gas.n
        if self.state is None or self.state.fast.shape[0] != n:
            self.state = SplitState.empty(n)
        sp = self.state
        coupling = self.coupling
        acc = gas.acc if coupling is None else gas.acc + coupling.acc
        if p.sph == "starsmasher":
            d = self.hydro.starsmasher_timesteps(gas, acc, p.cn1, p.cn2, p.cn3, p.cn4)
        else:
            d = self.hydro.particle_timesteps(gas, acc)
        for stage in self.limiters:
            limit = stage.timesteps(gas, points)
            if limit is not None:
                np.minimum(d, limit, out=d)
        d_sub = float(d.min())
        if coupling is not None and p.proximity == "starsmasher":
            prox = coupling.starsmasher_timesteps(gas, points, acc, p.cn5, p.cn6, p.cn7)
            d_sub = min(d_sub, p.substep_factor * float(prox.min()))
            np.minimum(d, prox, out=d)
        elif coupling is not None:
            prox = coupling.proximity_timesteps(gas, points)
            # gas orbiting inside the softening of a point mass has omega dt = C f: KDK's
            # energy error there scales as (C f)^2 and the well is deep, so f < 1
            prox *= self.hydro.p.courant * p.proximity_factor
            d_sub = min(d_sub, p.substep_factor * float(prox.min()))
            np.minimum(d, prox, out=d)
        # at most n - 1 fast: one particle's limit is left to set the step (fraction 1)
        k_max = min(int(p.subcycle_fraction * n), n - 1) if (
            coupling is not None and p.subcycle) else 0
        d_glob = float(d.min())   # one global step
        k = 0
        if k_max > 0:
            # with the split on, a global step too gives the gas deep in a well the
            # substeps' limit: with d.min() that gas stepped 4x longer whenever no split
            # paid, and the energy drifted (docs/log/2026-12-14-scenes.md)
            d_glob = d_sub
            # the k_max + 1 shortest limits, sorted; leaving out the k shortest makes the
            # step part[k] and costs k fast particles' pair sums on substeps of d_sub
            part = np.sort(np.partition(d, k_max)[:k_max + 1])
            ks = np.arange(k_max + 1)
            rate = n / part + FAST_COST * ks / d_sub   # work per unit time
            rate[part < 2.0 * d_glob] = np.inf   # not worth it below a doubled step
            rate[0] = n / d_glob
            k = int(np.argmin(rate))
        if k == 0:
            sp.dt_next = sp.dt_sub_next = d_glob
            sp.fast[:] = False
        else:
            sp.dt_next, sp.dt_sub_next = float(part[k]), d_sub
            sp.fast[:] = d < part[k]
        sp.acc_fast[:] = 0.0
        sp.du_fast[:] = 0.0
        sp.r_switch[:] = 0.0
        self._members = members = np.flatnonzero(sp.fast)
        if members.size:
            if self.gravity is not None:
                # the members' self-gravity from within R_i = 2 h_i + |v_i - v_pm| dt of
                # them (switched off by 2 R_i) takes the substeps: a source farther than
                # the member's own path over the step (relative to the point mass it
                # orbits) plus its softening pulls with a force that changes slowly on it
                pm_x, pm_v = points.positions(), points.velocities()
                d2 = ((gas.pos[members, None, :] - pm_x[None, :, :]) ** 2).sum(axis=2)
                v_rel = gas.vel[members] - pm_v[np.argmin(d2, axis=1)]
                sp.r_switch[members] = (2.0 * gas.h[members] + sp.dt_next
                                        * np.sqrt((v_rel * v_rel).sum(axis=1)))
            self._subset(gas, points, sp.acc_fast, sp.du_fast, update=False)
            gas.acc -= sp.acc_fast
            gas.du -= sp.du_fast

    def _subset(self, gas, points, acc, du, update: bool) -> None:
        """The fast part of every split stage's forces at the current state into acc, du."""
        for stage in self.split_stages:
            stage.subset(gas, points, self, acc, du, update=update)

    @property
    def members(self) -> np.ndarray:
        """The fast particles of the current step (indices, in the current order)."""
        return self._members

    @property
    def r_switch(self) -> np.ndarray:
        return self.state.r_switch

    # -- the substeps -----------------------------------------------------------------------
    def begin_step(self, gas) -> None:
        """At the start of a step, after the particles were sorted: the fast members, and
        their hydro neighbours (the other side of their pairs, du_fast != 0), whose density
        is not summed on the substeps but drifted from its value now
        (Hydro.predict_density); their Balsara factors stay those of the full pass."""
        sp = self.state
        self._members = np.flatnonzero(sp.fast)
        self._nbrs = np.flatnonzero((sp.du_fast != 0.0) & ~sp.fast) if self._members.size \
            else np.empty(0, np.int64)
        self._rho0, self._h0 = gas.rho[self._nbrs], gas.h[self._nbrs]

    def kick_members(self, gas, dt: float) -> None:
        """Kick the gas over dt with the fast particles' pairs."""
        if self._members.size:
            sp = self.state
            gas.vel += dt * sp.acc_fast
            gas.u += dt * sp.du_fast

    def substep(self, gas, points, tau: float, half: float, h: float) -> None:
        """The fast particles' pair forces at the end of a substep, tau after the step's
        start (substep length h, half = half the step), after the drift and the coupling.

        The fast pairs need v and u at the end of the substep. The slow kicks are impulses at
        the ends of the step, so the state carries half of the slow change in advance:
        predict with the slow derivatives spread over the step (at t0 + dt this is the state
        the closing slow forces see); without this the fast pairs see relative velocities
        off by ~dt/2 times the slow force, which is large wherever the split cuts a balanced
        pressure gradient."""
        if not self._members.size:
            return
        sp = self.state
        v_k, u_k = gas.vel.copy(), gas.u.copy()
        lag = tau - half
        gas.vel += 0.5 * h * (self.coupling.acc + sp.acc_fast) + lag * gas.acc
        gas.u += 0.5 * h * sp.du_fast + lag * gas.du
        np.maximum(gas.u, 0.0, out=gas.u)
        self.hydro.predict_density(gas, self._nbrs, self._rho0, self._h0, tau)
        self._subset(gas, points, sp.acc_fast, sp.du_fast, update=True)
        gas.vel[:], gas.u[:] = v_k, u_k

    def close(self, gas, points):
        """The slow part of this step's split at the state of the closing full force
        evaluation (the step's members, same pairs and switching radii): (acc, du) for the
        closing slow kick."""
        if self._members.size:
            fast_acc, fast_du = np.empty_like(gas.acc), np.empty_like(gas.du)
            self._subset(gas, points, fast_acc, fast_du, update=False)
            return gas.acc - fast_acc, gas.du - fast_du
        return gas.acc.copy(), gas.du.copy()

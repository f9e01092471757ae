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

Levels (timestep.levels = L > 1): the fast particles are not all given the shortest
substep but a power-of-two hierarchy of them, each particle the longest its own limit allows
(individual block timesteps, Makino 1991; r-RESPA nested once per level, Tuckerman et al.
1992 sec. III). Level 0 is the slow step dt; level m >= 1 takes substeps
h_m = dt / (n_1 2^(m-1)), the finest (m = L) those of the coupling. A pair force belongs to the
level of its faster particle: F_m is the sum of the pairs (hydro, and the switched near field
of self-gravity) whose faster particle is on level m, both sides, so the slow forces are the
full pass less F_1 + ... + F_L and every part is still a sum of equal and opposite pairs.
Each F_m is kicked as a symmetric kick-drift-kick of its own substep; the members of the
levels that end a substep have their density summed again there, every other particle that
pairs with them has its density drifted from its last sum (Hydro.predict_density). A particle
is fast when its limit is below dt, and its level is the coarsest whose substep is within its
own substep limit (the proximity limits x timestep.substep_factor, and its SPH limits); the
limiter of Saitoh & Makino (2009, hybrid.sph.limiter) keeps neighbours within two levels.
L = 1 is the two-level split above, step for step.

A coupling may name particles that must be fast whatever their limits
(PointMassCoupling.must_be_fast): with StarSmasher's averaged softening, every particle
whose kernel may reach a point mass during the step, whose force and grad-h term follow the
point mass's motion (left slow, they made the split first order in the step;
docs/log/2026-12-22-averaged-softening.md). They go on the finest level.

Keys: the [timestep] section (hybrid.scene.TimestepParams): proximity_factor, subcycle,
subcycle_fraction, substep_factor, levels; they act on every point mass, the BH and a star's
core alike. timestep.sph and proximity = "starsmasher" (with cn1-cn7) replace the gas's own
limits and the proximity limits by StarSmasher's (tstep.f; hybrid.sph.timestep and
hybrid.gravity.point_mass.starsmasher_timesteps).
"""
from __future__ import annotations

import math
from dataclasses import dataclass
from typing import Optional

import numba as nb
import numpy as np

from hybrid.sph.limiter import neighbour_limit

__all__ = ["Bridge", "SplitState", "FAST_COST", "LEVEL_CALL_COST", "LIMITER"]

# One fast particle's substep (its pair sums, both sides, its density and its near-field
# self-gravity) costs about this many particle updates of a full force pass: measured 33 vs
# 40 us per particle (thesis scene, N = 1e4, t = 60 state, 2 threads). Used to choose how
# many particles are fast (Bridge.split).
FAST_COST = 0.8
# A level's force evaluation on a substep has a part that grows with N, not with its members
# (the per-particle terms, the tree's bounds, the work items' arrays): about this many
# full-pass particle updates per particle of the gas. Used to choose how many levels to use.
# `python benchmarks/subset_cost.py RUN_DIR` on the thesis_sink states at N = 2000, t = 50
# and 125 (one thread, 2026-12-18, the kernels of 93f4cec): 0.010 and 0.016 N (and 1.5-1.7
# full-pass updates for each fast particle there, against FAST_COST's 0.8 of the t = 60
# state above).
LEVEL_CALL_COST = 0.01
# Saitoh & Makino (2009): with timestep.levels > 1 no particle's limit exceeds this times the
# shortest of its neighbours' (hybrid.sph.limiter)
LIMITER = 4.0


# The substeps' updates of the whole gas in one pass each, without numpy's temporaries
# (a late substep of the thesis's method at N = 1000 took ~25 us in them, 2026-12-22);
# each element is computed in numpy's order, so the results are those of the numpy
# expressions they replace to the bit.
@nb.njit(cache=True)
def _kick(vel, u, acc, du, dt):
    """vel += dt acc, u += dt du."""
    for i in range(u.shape[0]):
        vel[i, 0] += dt * acc[i, 0]
        vel[i, 1] += dt * acc[i, 1]
        vel[i, 2] += dt * acc[i, 2]
        u[i] += dt * du[i]


@nb.njit(cache=True)
def _predict(vel, u, acc_c, acc_f, acc_s, du_f, du_s, half_h, lag):
    """vel += half_h (acc_c + acc_f) + lag acc_s, u += half_h du_f + lag du_s, u >= 0
    (a NaN stays one)."""
    for i in range(u.shape[0]):
        for d in range(3):
            vel[i, d] += half_h * (acc_c[i, d] + acc_f[i, d]) + lag * acc_s[i, d]
        u[i] += half_h * du_f[i] + lag * du_s[i]
        if u[i] < 0.0:
            u[i] = 0.0


@dataclass
class SplitState:
    """The split chosen at the end of the last step (what the next step runs with).

    level (N,) int8: each particle's level (0 slow, 1..L fast; L = n_levels); acc_lv
    (L, N, 3), du_lv (L, N): F_m, the part of the slow stages' forces of the pairs whose
    faster particle is on level m + 1 (both sides; the Bridge took their sum out of gas.acc,
    gas.du); r_switch (N,): a fast particle's self-gravity switching radius (0 for the
    others); dt_next, dt_sub_next: the next step and its finest substep's limit."""

    level: np.ndarray
    acc_lv: np.ndarray
    du_lv: np.ndarray
    r_switch: np.ndarray
    dt_next: float = 0.0
    dt_sub_next: float = 0.0

    ARRAYS = ("level", "acc_lv", "du_lv", "r_switch")
    # the arrays whose particle axis is the second
    _BY_LEVEL = ("acc_lv", "du_lv")

    @classmethod
    def empty(cls, n: int, n_levels: int = 1) -> "SplitState":
        return cls(np.zeros(n, np.int8), np.zeros((n_levels, n, 3)), np.zeros((n_levels, n)),
                   np.zeros(n))

    @property
    def n_levels(self) -> int:
        return self.acc_lv.shape[0]

    @property
    def fast(self) -> np.ndarray:
        """(N,) bool: the fast particles (any level above 0)."""
        return self.level > 0

    @property
    def acc_fast(self) -> np.ndarray:
        """(N, 3): the fast part of the slow stages' forces, every level's."""
        return self.acc_lv.sum(axis=0)

    @property
    def du_fast(self) -> np.ndarray:
        return self.du_lv.sum(axis=0)

    @property
    def members(self) -> np.ndarray:
        """Indices of the fast particles."""
        return np.flatnonzero(self.level)

    def reorder(self, order: np.ndarray) -> None:
        for name in self.ARRAYS:
            a = getattr(self, name)
            a = a[:, order] if name in self._BY_LEVEL else a[order]
            setattr(self, name, np.ascontiguousarray(a))


class _Level:
    """What a slow stage's ``subset`` computes on one level: the pairs of ``members`` (the
    level's particles) with no particle of ``exclude`` (the faster levels'; None when there
    are none), the members' switching radii ``r_switch``; ``update``: the particles whose
    density is summed again first (the members of every level ending the substep)."""

    __slots__ = ("members", "exclude", "r_switch", "update")

    def __init__(self, members, exclude, r_switch, update):
        self.members, self.exclude, self.r_switch, self.update = (members, exclude, r_switch,
                                                                  update)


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
        # set at the start of each step (begin_step): the fast particles, by level
        # (_level[m - 1]: level m; _at_least[m - 1]: levels >= m), the particles whose
        # density is drifted on a substep ending level m (_nbrs[m - 1]) and the density
        # each particle was last summed or drifted from (_rho_ref, _h_ref at _t_ref)
        self._members = np.empty(0, np.int64)
        self._level: list = []
        self._at_least: list = []
        self._nbrs: list = []
        self._rho_ref = self._h_ref = self._t_ref = None
        self._strides = (1,)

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
            if p.dynamical_limit:
                limits += ", and at most cn6 (r^3/GM)^(1/2) (timestep.dynamical_limit)"
        else:
            limits += (f"; point-mass proximity r/v, sqrt(r/a) x {p.proximity_factor:g} "
                       "(StarSmasher dt5, dt6)")
        if p.subcycle:
            limits += (f"; the coupling, and the hydro pairs and near-field self-gravity of up "
                       f"to the fastest {p.subcycle_fraction:g} of the gas, take substeps "
                       f"(proximity limits x {p.substep_factor:g}; r-RESPA, Tuckerman et al. "
                       "1992)")
            if p.levels > 1:
                limits += (f", on up to {p.levels} power-of-two levels of substeps, each "
                           f"particle's the longest its limits allow, neighbours within "
                           f"{LIMITER:g}x (Saitoh & Makino 2009)")
        return limits

    # -- per-particle arrays ----------------------------------------------------------------
    def reorder(self, order: np.ndarray) -> None:
        """The gas was permuted by ``order``, or reduced to it (a sink swallowed the rest,
        mid-step): the split's arrays follow, and the step's members and their neighbours
        are renumbered (the swallowed ones dropped)."""
        if self.state is None:
            return
        n_old = self.state.level.shape[0]
        self.state.reorder(order)
        if not (self._members.size or any(a.size for a in self._nbrs)):
            return  # nothing to renumber (no split this step): no N-long map
        new = np.full(n_old, -1, np.int64)
        new[order] = np.arange(len(order))

        def renumber(idx):
            m = new[idx]
            return m[m >= 0]

        self._members = renumber(self._members)
        self._level = [renumber(a) for a in self._level]
        self._at_least = [renumber(a) for a in self._at_least]
        self._nbrs = [renumber(a) for a in self._nbrs]
        if self._rho_ref is not None:
            self._rho_ref, self._h_ref, self._t_ref = (self._rho_ref[order], self._h_ref[order],
                                                       self._t_ref[order])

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
        """The split of ``saved`` (read from a checkpoint; one written before levels, with
        the fast mask and one fast part, is a split of one level)."""
        if "level" in saved:
            arrays = {k: np.array(saved[k]) for k in SplitState.ARRAYS}
        else:
            arrays = dict(level=np.array(saved["fast"]).astype(np.int8),
                          acc_lv=np.array(saved["acc_fast"])[None],
                          du_lv=np.array(saved["du_fast"])[None],
                          r_switch=np.array(saved["r_switch"]))
        self.state = SplitState(**arrays, dt_next=float(saved["dt_next"]),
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
        proximity limit among the shortest) runs exactly as with one global step.

        With timestep.levels = L > 1 each fast particle takes the substeps of its own level
        (module docstring): the limits first pass the Saitoh & Makino limiter (no limit
        above LIMITER times a neighbour's), k minimises N / d_(k) + FAST_COST sum_q 1/e_q
        over the k fastest (e_q: particle q's substep limit rounded down to d_sub 2^j), and
        the number of levels (up to L) the estimated work of the step, FAST_COST times the
        members' substeps plus LEVEL_CALL_COST N per level evaluated."""
        p, n = self.p, gas.n
        if self.state is None or self.state.level.shape[0] != n:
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
        levels = p.levels if (coupling is not None and p.subcycle) else 1
        d_own = d.copy() if levels > 1 else None   # each particle's substep limit
        d_sub = float(d.min())
        if coupling is not None and p.proximity == "starsmasher":
            prox = coupling.starsmasher_timesteps(gas, points, acc, p.cn5, p.cn6, p.cn7,
                                                  dynamical=p.dynamical_limit)
            d_sub = min(d_sub, p.substep_factor * float(prox.min()))
            np.minimum(d, prox, out=d)
        elif coupling is not None:
            prox = coupling.proximity_timesteps(gas, points)
            # gas orbiting inside the softening of a point mass has omega dt = C f: KDK's
            # energy error there scales as (C f)^2 and the well is deep, so f < 1
            prox *= self.hydro.p.courant * p.proximity_factor
            d_sub = min(d_sub, p.substep_factor * float(prox.min()))
            np.minimum(d, prox, out=d)
        if levels > 1:
            np.minimum(d_own, p.substep_factor * prox, out=d_own)
            lists = self.hydro.pair_lists()
            if lists is not None:
                # among the fast particles (a slow particle's pairs with a fast one are
                # the fast one's, on its level: the limiter need not reach the slow gas)
                np.minimum(d_own, neighbour_limit(lists, d_own, LIMITER), out=d_own)
            d_sub = float(d_own.min())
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
            ks = np.arange(k_max + 1)
            if levels == 1:
                # the k_max + 1 shortest limits, sorted; leaving out the k shortest makes
                # the step part[k] and costs k fast particles' pair sums on substeps of d_sub
                part = np.sort(np.partition(d, k_max)[:k_max + 1])
                rate = n / part + FAST_COST * ks / d_sub   # work per unit time
            else:
                idx = np.argpartition(d, k_max)[:k_max + 1]
                idx = idx[np.argsort(d[idx], kind="stable")]
                part = d[idx]
                # each fast particle's substeps per unit time, on its own level
                e = d_sub * np.exp2(np.minimum(np.floor(np.log2(d_own[idx] / d_sub)),
                                               levels - 1))
                rate = n / part + FAST_COST * np.concatenate(([0.0], np.cumsum(1.0 / e)[:-1]))
            rate[part < 2.0 * d_glob] = np.inf   # not worth it below a doubled step
            rate[0] = n / d_glob
            k = int(np.argmin(rate))
        n_levels = 1
        if k == 0:
            sp.dt_next = sp.dt_sub_next = d_glob
            level = np.zeros(n, np.int8)
        else:
            sp.dt_next, sp.dt_sub_next = float(part[k]), d_sub
            fast = d < part[k]
            # particles whose forces follow the point masses' motion in a way the slow
            # forces cannot (the averaged softening's grad-h term): fast, on the finest
            # level
            must = coupling.must_be_fast(gas, points, sp.dt_next)
            if must is not None:
                fast |= must
            level = fast.astype(np.int8)
            if levels > 1:
                if must is not None:
                    # on the finest level whatever their own limits: the level count
                    # must see them there (placed after it, they left coarser levels
                    # empty: substeps with no work, and the lost update above)
                    d_own[must] = d_sub
                n_levels, lv = self._levels(sp.dt_next, d_sub, d_own[fast], levels, n)
                level[fast] = lv
                if must is not None:
                    level[must] = n_levels
        sp.level = level
        if sp.acc_lv.shape[0] != n_levels:
            sp.acc_lv, sp.du_lv = np.zeros((n_levels, n, 3)), np.zeros((n_levels, n))
        else:
            sp.acc_lv[:] = 0.0
            sp.du_lv[:] = 0.0
        sp.r_switch[:] = 0.0
        self._set_levels()
        members = self._members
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
            self._evaluate(gas, points, 1, sp.acc_lv, sp.du_lv, update=False)
            gas.acc -= sp.acc_fast
            gas.du -= sp.du_fast

    @staticmethod
    def _levels(dt: float, d_sub: float, d_own: np.ndarray, levels: int, n: int):
        """(L, the fast particles' levels) for a step dt whose finest substep is at most
        d_sub: of L = 1..levels, the one of least estimated work per step (FAST_COST per
        member and substep, LEVEL_CALL_COST n per level evaluated on a substep)."""
        n_tot = math.ceil(dt / d_sub * (1 - 1e-12))
        # a particle's finest-substep multiple it may take: 2^j <= d_own / d_sub
        j = np.floor(np.log2(np.maximum(d_own / d_sub, 1.0))).astype(np.int64)
        best = None
        for big_l in range(1, levels + 1):
            if big_l > 1 and 2 ** (big_l - 2) >= n_tot:
                break   # the coarsest fast level would be no longer than the step
            n_1 = math.ceil(n_tot / 2 ** (big_l - 1))
            lv = np.clip(big_l - j, 1, big_l)
            counts = np.bincount(lv, minlength=big_l + 1)[1:]
            subs = n_1 * 2.0 ** np.arange(big_l)          # level m's substeps per step
            work = (FAST_COST * float((counts * subs).sum())
                    + LEVEL_CALL_COST * n * float(subs[counts > 0].sum()))
            if best is None or work < best[0]:
                best = (work, big_l, lv.astype(np.int8))
        return best[1], best[2]

    @staticmethod
    def substep_plan(dt: float, dt_sub: float, n_levels: int) -> tuple[int, tuple[int, ...]]:
        """(K, strides) for a step of dt on n_levels levels whose finest substep may be at
        most dt_sub: K finest substeps, and level m's substep is strides[m - 1] of them
        (strides[-1] = 1)."""
        n_1 = max(1, math.ceil(dt / (dt_sub * 2 ** (n_levels - 1)) * (1 - 1e-12)))
        return (n_1 * 2 ** (n_levels - 1),
                tuple(2 ** (n_levels - m) for m in range(1, n_levels + 1)))

    def substeps(self, dt: float) -> tuple[int, tuple[int, ...]]:
        """The plan of the step about to be taken, of dt (the planned one, or shorter to
        land on an output time): substep_plan with the split's levels and finest limit,
        kept for the step's kicks and substeps."""
        sp = self.state
        k, self._strides = self.substep_plan(dt, sp.dt_sub_next, sp.n_levels)
        return k, self._strides

    def _set_levels(self) -> None:
        sp = self.state
        self._members = np.flatnonzero(sp.level)
        big_l = sp.n_levels
        if big_l == 1:
            self._level = self._at_least = [self._members]
        else:
            self._level = [np.flatnonzero(sp.level == m) for m in range(1, big_l + 1)]
            self._at_least = [np.flatnonzero(sp.level >= m) for m in range(1, big_l + 1)]

    def _evaluate(self, gas, points, first: int, acc_lv, du_lv, update: bool) -> None:
        """F_m of levels m = first..L at the current state into acc_lv[m - 1], du_lv[m - 1];
        ``update``: sum the density of every particle of these levels first."""
        big_l = len(self._level)
        sp = self.state
        # the density of every particle of levels first..L is summed once, before the
        # first of them with members computes its pairs: on the level ``first`` itself it
        # was lost whenever that level was empty (its members then took the finer levels'
        # forces at a stale h; with the averaged softening that made the split's energy
        # error first order, docs/log/2026-12-22-averaged-softening.md)
        pending = self._at_least[first - 1] if update else None
        for m in range(first, big_l + 1):
            members = self._level[m - 1]
            acc, du = acc_lv[m - 1], du_lv[m - 1]
            if not members.size:
                acc[:] = 0.0
                du[:] = 0.0
                continue
            view = _Level(members, self._at_least[m] if m < big_l else None, sp.r_switch,
                          pending)
            pending = None
            for stage in self.split_stages:
                stage.subset(gas, points, view, acc, du, update=view.update is not None)

    @property
    def members(self) -> np.ndarray:
        """The fast particles of the current step (indices, in the current order)."""
        return self._members

    @property
    def r_switch(self) -> np.ndarray:
        return self.state.r_switch

    # -- the substeps -----------------------------------------------------------------------
    def begin_step(self, gas) -> None:
        """At the start of a step, after the particles were sorted: the fast members by
        level, and their hydro neighbours (the other side of their pairs, du != 0) on
        slower levels, whose density is not summed on a substep but drifted from its last
        sum (Hydro.predict_density); their Balsara factors stay those of the full pass."""
        sp = self.state
        self._set_levels()
        if not self._members.size:
            self._nbrs = []
            return
        big_l = sp.n_levels
        if big_l == 1:
            self._nbrs = [np.flatnonzero((sp.du_lv[0] != 0.0) & ~sp.fast)]
        else:
            touched = np.zeros(gas.n, np.bool_)
            self._nbrs = [None] * big_l
            for m in range(big_l, 0, -1):
                touched |= sp.du_lv[m - 1] != 0.0
                self._nbrs[m - 1] = np.flatnonzero(touched & (sp.level < m))
        self._rho_ref, self._h_ref = gas.rho.copy(), gas.h.copy()
        self._t_ref = np.zeros(gas.n)

    def kick_levels(self, gas, k: int, h: float) -> None:
        """At the boundary k (in finest substeps of length h from the step's start): kick
        the gas over half a substep of every level whose substeps start or end there with
        that level's pairs (k = 0 and k = K: every level)."""
        if self._members.size:
            sp = self.state
            for m, stride in enumerate(self._strides):
                if k % stride == 0 and self._level[m].size:
                    _kick(gas.vel, gas.u, sp.acc_lv[m], sp.du_lv[m], 0.5 * h * stride)

    def substep(self, gas, points, k: int, tau: float, half: float, h: float) -> None:
        """The pair forces of the levels whose substeps end at the end of finest substep
        k (1-based, tau = k h after the step's start; half = half the step), after the
        drift and the coupling.

        The pairs need v and u at tau. The kicks of the other levels are impulses at the
        ends of their substeps, so the state carries part of their change in advance:
        predict with each level's forces spread over its substep (and the slow ones over
        the step; at t0 + dt this is the state the closing slow forces see); without this
        the fast pairs see relative velocities off by ~dt/2 times the slow force, which is
        large wherever the split cuts a balanced pressure gradient."""
        if not self._members.size:
            return
        sp = self.state
        strides = self._strides
        first = next(m for m, s in enumerate(strides, 1) if k % s == 0)
        v_k, u_k = gas.vel.copy(), gas.u.copy()
        lag = tau - half
        if len(strides) == 1:
            _predict(gas.vel, gas.u, self.coupling.acc, sp.acc_lv[0], gas.acc, sp.du_lv[0],
                     gas.du, 0.5 * h, lag)
        else:
            gas.vel += 0.5 * h * self.coupling.acc + lag * gas.acc
            gas.u += lag * gas.du
            for m, s in enumerate(strides):
                # tau less the middle of level m's current substep
                c = h * (k - ((k - 1) // s) * s - 0.5 * s)
                gas.vel += c * sp.acc_lv[m]
                gas.u += c * sp.du_lv[m]
            np.maximum(gas.u, 0.0, out=gas.u)
        nbrs = self._nbrs[first - 1]
        self.hydro.predict_density(gas, nbrs, self._rho_ref[nbrs], self._h_ref[nbrs],
                                   tau - self._t_ref[nbrs] if first > 1 else tau)
        self._evaluate(gas, points, first, sp.acc_lv, sp.du_lv, update=True)
        self.coupling.density_summed(gas, points, self._at_least[first - 1])
        if len(strides) > 1:
            summed = self._at_least[first - 1]
            self._rho_ref[summed], self._h_ref[summed] = gas.rho[summed], gas.h[summed]
            self._t_ref[summed] = tau
        gas.vel[:], gas.u[:] = v_k, u_k

    def close(self, gas, points):
        """The slow part of this step's split at the state of the closing full force
        evaluation (the step's members, same pairs and switching radii): (acc, du) for the
        closing slow kick."""
        if self._members.size:
            big_l = len(self._level)
            fast_acc, fast_du = np.empty((big_l,) + gas.acc.shape), np.empty((big_l, gas.n))
            self._evaluate(gas, points, 1, fast_acc, fast_du, update=False)
            # (a sum over one level is that level's array to the bit)
            return gas.acc - fast_acc.sum(axis=0), gas.du - fast_du.sum(axis=0)
        return gas.acc.copy(), gas.du.copy()

"""The BH as a sink particle: gas that falls in is swallowed (accretion.sink = true).

Beyond the thesis (which keeps M_BH fixed and removes no gas): the accretion checks of Bate,
Bonnell & Price 1995 (MNRAS 277, 362, sec. 2.3) as Phantom applies them (Price et al. 2018,
PASA 35, e031, sec. 2.8.2; its ptmass_accrete). A gas particle at d = |x - x_BH| is
swallowed

* always when d < f_acc r_acc;
* when d < r_acc only if it is bound to the BH, e = |v - v_BH|^2 / 2 - G M / d < 0, more
  bound to it than to any other point mass (the same e with that one's mass, position and
  velocity), and its specific angular momentum about the BH is small enough to fall in,
  |(x - x_BH) x (v - v_BH)| < sqrt(G M r_acc).

The checks use the point masses unsoftened (the sink's own criterion, BBP95), and the state
the driver hands over between two steps, where every kick is done and the state is
synchronised (hybrid.driver.Simulation._accrete): the energy a particle takes out is its
energy at that state, and every force is brought up to date without the swallowed
particles before the next step (Simulation._forces_without: the pairs the swallow changes,
as a new evaluation would give them), so each force of a step stays a sum of equal and
opposite pair forces.

What a swallow does, one particle at a time, nearest first (mass m, BH mass M):

* the BH takes the mass and the momentum: M' = M + m at the centre of mass of the two,
  v' = (M v_BH + m v) / M' (REBOUND's particle, hybrid.nbody.PointMasses.set_particle);
* the orbital angular momentum of the pair about its centre of mass, mu (x - x_BH) x
  (v - v_BH) with mu = M m / M', goes to the BH's spin (RunState.bh_spin_*), so gas + point
  masses + spin is conserved exactly (the two-body split of L; Phantom adds m instead of
  mu, the same for m << M);
* the energy that leaves the system as the gas described it, e_acc (RunState.e_acc_cum):
  the particle's kinetic and internal energy, its potential energy with the rest of the gas
  (the pair potential of hybrid.gravity.direct) and with the point masses (the coupling's
  softened form, hybrid.gravity.point_mass), less what the grown BH at its new place and
  velocity holds (its kinetic energy and its potential energy in the rest of the gas and
  the other point masses), and less the energy the remaining gas gains as its neighbours'
  smoothing lengths (the softening of its self-gravity) adjust to the loss
  (``_softening_jump``): e_tot + e_acc_cum - e_fb_cum is conserved. The kinetic energy lost
  in the merge, mu |v - v_BH|^2 / 2, is part of it.

The removed particles leave every gas array (the driver takes them out of the gas, the
stages and the split; hybrid.driver.Simulation._accrete). ``mdot`` is the mass swallowed over
the last step per unit time: with accretion.rate = "sink" it powers the feedback instead of
the Bondi-Hoyle rate (hybrid.bh.stage).
"""
from __future__ import annotations

import math

import numba as nb
import numpy as np

from hybrid.bh.rates import distances2
from hybrid.gravity.point_mass import pair_factors
from hybrid.kernels import pair_potential_factor
from hybrid.sph.density import compute_density
from hybrid.stage import Stage

__all__ = ["Sink", "select_accreted"]


@nb.njit(cache=True)
def _gas_potential_at(pos, mass, h, alive, x, eps, average, kid):
    """Potential at point x of the alive gas as a point mass of softening eps feels it
    (the coupling's pair form, hybrid.gravity.point_mass; G = 1)."""
    phi = 0.0
    for k in range(pos.shape[0]):
        if not alive[k]:
            continue
        dx = pos[k, 0] - x[0]
        dy = pos[k, 1] - x[1]
        dz = pos[k, 2] - x[2]
        r = math.sqrt(dx * dx + dy * dy + dz * dz)
        f, p = pair_factors(r, eps, h[k], average, kid)
        phi -= mass[k] * p
    return phi


@nb.njit(cache=True)
def _softening_energy_change(pos, mass, h_old, h_new, changed, eps, pm_mass, pm_pos,
                             self_gravity, average, kid):
    """E(h_new) - E(h_old) at fixed positions, for h that differ only at ``changed``: the
    self-gravity's pairs with at least one changed particle (each pair once) and, with the
    averaged coupling, the changed particles' pairs with the point masses.

    A pair farther apart than both kernels that change (2 max(h_old, h_new) of each changed
    particle in it) has the Newtonian 1 / r with either h, so its term is exactly zero and
    is not evaluated: the sum is the same to the bit, for a distance test per pair instead
    of four kernel potentials (thesis_sink at N = 1e4, t = 100, cProfile of 10 steps:
    16.7 -> 4.5 ms a call)."""
    n = pos.shape[0]
    de = 0.0
    for a in range(n):
        if not changed[a]:
            continue
        if self_gravity:
            ra = 2.0 * max(h_old[a], h_new[a])
            # a hair beyond ra^2: sqrt(r2) >= ra then holds in floating point too, so every
            # pair left out is one the kernels take as Newtonian
            ra2 = ra * ra * (1.0 + 1e-12)
            for b in range(n):
                if b == a or (changed[b] and b < a):
                    continue
                dx = pos[a, 0] - pos[b, 0]
                dy = pos[a, 1] - pos[b, 1]
                dz = pos[a, 2] - pos[b, 2]
                r2 = dx * dx + dy * dy + dz * dz
                if r2 >= ra2:
                    if not changed[b]:
                        continue
                    rb = 2.0 * max(h_old[b], h_new[b])
                    if r2 >= rb * rb * (1.0 + 1e-12):
                        continue
                r = math.sqrt(r2)
                de -= mass[a] * mass[b] * (pair_potential_factor(r, h_new[a], h_new[b], kid)
                                           - pair_potential_factor(r, h_old[a], h_old[b], kid))
        if average:
            for k in range(pm_mass.shape[0]):
                dx = pos[a, 0] - pm_pos[k, 0]
                dy = pos[a, 1] - pm_pos[k, 1]
                dz = pos[a, 2] - pm_pos[k, 2]
                r = math.sqrt(dx * dx + dy * dy + dz * dz)
                de -= mass[a] * pm_mass[k] * (pair_factors(r, eps[k], h_new[a], True, kid)[1]
                                              - pair_factors(r, eps[k], h_old[a], True, kid)[1])
    return de


@nb.njit(cache=True)
def _self_potential(pos, mass, h, alive, j, kid):
    """Potential at gas particle j of the other alive gas, -sum_k m_k P_jk with the
    symmetric kernel-softened pair factor of the self-gravity (hybrid.gravity.direct)."""
    phi = 0.0
    for k in range(pos.shape[0]):
        if k == j or not alive[k]:
            continue
        dx = pos[k, 0] - pos[j, 0]
        dy = pos[k, 1] - pos[j, 1]
        dz = pos[k, 2] - pos[j, 2]
        r = math.sqrt(dx * dx + dy * dy + dz * dz)
        phi -= mass[k] * pair_potential_factor(r, h[j], h[k], kid)
    return phi


def select_accreted(pos, vel, d2, ibh, pm_mass, pm_pos, pm_vel, r_acc, f_acc):
    """Indices of the gas the BH (point mass ibh) swallows, nearest first (module
    docstring: BBP95's checks); ``d2``: each particle's |x - x_BH|^2. G = 1."""
    cand = np.flatnonzero(d2 < r_acc * r_acc)
    if cand.size == 0:
        return cand
    m_bh, x_bh, v_bh = pm_mass[ibh], pm_pos[ibh], pm_vel[ibh]
    d = np.sqrt(d2[cand])
    dx, dv = pos[cand] - x_bh, vel[cand] - v_bh
    with np.errstate(divide="ignore"):
        e = 0.5 * (dv * dv).sum(axis=1) - m_bh / d
    j = np.cross(dx, dv)
    take = (e < 0.0) & ((j * j).sum(axis=1) < m_bh * r_acc)
    for k in range(pm_mass.shape[0]):
        if k == ibh:
            continue
        dk = pos[cand] - pm_pos[k]
        vk = vel[cand] - pm_vel[k]
        e_k = 0.5 * (vk * vk).sum(axis=1) - pm_mass[k] / np.sqrt((dk * dk).sum(axis=1))
        take &= e < e_k
    take |= d < f_acc * r_acc
    out = cand[take]
    return out[np.argsort(d[take], kind="stable")]


class Sink(Stage):
    """The BH swallows the gas that falls into its accretion radius (module docstring)."""

    name = "bh.sink"
    level = "slow"

    def __init__(self, acc, bh, hydro, self_gravity: bool, average: bool):
        self.r_acc = acc.accretion_radius(bh)
        self.f_acc = acc.f_acc
        # the hydro's kernel and h-rho law: the neighbours' h after a swallow (the ledger)
        self.hydro = hydro
        self.kid = int(hydro.kid)
        self.self_gravity = bool(self_gravity)
        self.average = bool(average)
        self.mdot = 0.0          # mass swallowed over the last step / its length
        self._d2 = None

    def describe(self) -> str:
        return (f"sink: gas within {self.f_acc:g} x r_acc = {self.f_acc * self.r_acc:g} Rsun "
                f"swallowed, within r_acc = {self.r_acc:g} Rsun if bound, most bound to the "
                "BH and j < sqrt(G M r_acc); mass, momentum and spin to the BH")

    def references(self) -> tuple[str, ...]:
        return ("Bate, Bonnell & Price 1995, MNRAS 277, 362, sec. 2.3 (accretion checks)",
                "Price et al. 2018, PASA 35, e031, sec. 2.8.2 (Phantom's sink particles)")

    # no forces of its own to bring up to date after a swallow
    LOCAL_REMOVAL = True

    def accrete(self, gas, points, run, dt: float):
        """Swallow what the checks select: the BH takes mass, momentum and spin, the
        run's ledgers the energy (module docstring); returns the swallowed indices."""
        ibh = points.index("bh")
        pm_m, pm_x, pm_v = points.masses(), points.positions(), points.velocities()
        if self._d2 is None or self._d2.shape[0] != gas.n:
            self._d2 = np.empty(gas.n)
        distances2(gas.pos, pm_x[ibh], self._d2)
        idx = select_accreted(gas.pos, gas.vel, self._d2, ibh, pm_m, pm_x, pm_v,
                              self.r_acc, self.f_acc)
        self.mdot = 0.0
        if idx.size == 0:
            return idx
        e_acc, m_in, spin, (m_bh, x_bh, v_bh) = self._swallow(gas, idx, ibh, pm_m, pm_x,
                                                              pm_v, points.softenings)
        pm_m[ibh], pm_x[ibh] = m_bh, x_bh
        e_acc -= self._softening_jump(gas, idx, pm_m, pm_x, points.softenings)
        points.set_particle(ibh, m_bh, x_bh, v_bh)
        run.e_acc_cum += e_acc
        run.m_acc_cum += m_in
        run.n_acc += int(idx.size)
        run.bh_spin_x += spin[0]
        run.bh_spin_y += spin[1]
        run.bh_spin_z += spin[2]
        self.mdot = m_in / dt if dt > 0.0 else 0.0
        return idx

    def _softening_jump(self, gas, idx, pm_m, pm_x, pm_soft) -> float:
        """The energy the remaining gas gains as its softening lengths adjust to the loss:
        the neighbours of the swallowed particles lose density, so their h grows at the
        next density pass, and the kernel-softened self-gravity (and the averaged
        coupling) depends on h. At the current positions, the neighbours' h with the
        swallowed particles present and without them (the hydro's h-rho law); the energy
        change between the two is a jump of the swallow (not of the step), ~1e-3 of a
        swallowed particle's energy, the same at every step size (measured 2026-12-17)."""
        if not (self.self_gravity or self.average):
            return 0.0
        hy, p = self.hydro, self.hydro.p
        keep = np.ones(gas.n, np.bool_)
        keep[idx] = False
        # whose density sum held a swallowed particle: only their h changes (the set the
        # driver's force update after the swallow uses too)
        near = hy.density_neighbours(gas, idx)
        if not near.any():
            return 0.0
        # Newton to 1e-10 h (the passes' 1e-6 leaves ~1e-9 of |E| in the ledger with the
        # averaged coupling, where 15 Msun sit in each energy's dependence on h)
        kw = dict(kid=self.kid, n_ngb=p.n_neighbours, hfloor=p.hfloor, hceiling=p.hceiling,
                  law=p.h_law, box=hy.box, tol=1e-10)
        # the hydro's trees: its last pass's (these positions), and the one of the gas
        # left, which its force update after the swallow then takes over (Hydro.tree_without)
        h_with = gas.h.copy()
        compute_density(gas.pos, gas.mass, h_with, active=near, tree=hy.current_tree(gas),
                        **kw)
        pos, mass = gas.pos[keep], gas.mass[keep]
        h_old, changed = h_with[keep], near[keep]
        h_new = h_old.copy()
        compute_density(pos, mass, h_new, active=changed,
                        tree=hy.tree_without(gas, np.flatnonzero(keep)), **kw)
        return _softening_energy_change(pos, mass, h_old, h_new, changed,
                                        np.ascontiguousarray(pm_soft, np.float64), pm_m,
                                        pm_x, self.self_gravity, self.average, self.kid)

    def _swallow(self, gas, idx, ibh, pm_m, pm_x, pm_v, pm_soft):
        """The merges one by one (module docstring): (e_acc, mass taken, spin taken,
        (M, x, v) of the BH after)."""
        alive = np.ones(gas.n, np.bool_)
        m_bh, x_bh, v_bh = float(pm_m[ibh]), pm_x[ibh].copy(), pm_v[ibh].copy()
        others = [k for k in range(pm_m.shape[0]) if k != ibh]
        eps_bh = float(pm_soft[ibh])
        e_acc = m_in = 0.0
        spin = np.zeros(3)

        def well(x):
            # potential at the BH's place of everything but the BH and the swallowed gas
            phi = _gas_potential_at(gas.pos, gas.mass, gas.h, alive, x, eps_bh, self.average,
                                    self.kid)
            for k in others:
                phi -= pm_m[k] / math.sqrt(float(((x - pm_x[k]) ** 2).sum()))
            return phi

        for j in idx:
            alive[j] = False
            m, x, v = float(gas.mass[j]), gas.pos[j], gas.vel[j]
            phi_gas = (_self_potential(gas.pos, gas.mass, gas.h, alive, j, self.kid)
                       if self.self_gravity else 0.0)
            # the point masses' coupling potential at the particle (the BH as it is now)
            phi_pm = 0.0
            for k in range(pm_m.shape[0]):
                xk, mk = (x_bh, m_bh) if k == ibh else (pm_x[k], pm_m[k])
                r = math.sqrt(float(((x - xk) ** 2).sum()))
                phi_pm -= mk * pair_factors(r, pm_soft[k], gas.h[j], self.average,
                                            self.kid)[1]
            m_new = m_bh + m
            x_new = (m_bh * x_bh + m * x) / m_new
            v_new = (m_bh * v_bh + m * v) / m_new
            spin += (m_bh * m / m_new) * np.cross(x - x_bh, v - v_bh)
            before = (0.5 * m * float(v @ v) + m * gas.u[j] + m * (phi_gas + phi_pm)
                      + 0.5 * m_bh * float(v_bh @ v_bh) + m_bh * well(x_bh))
            after = 0.5 * m_new * float(v_new @ v_new) + m_new * well(x_new)
            e_acc += before - after
            m_in += m
            m_bh, x_bh, v_bh = m_new, x_new, v_new
        return e_acc, m_in, spin, (m_bh, x_bh, v_bh)

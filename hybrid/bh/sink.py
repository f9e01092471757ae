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

With accretion.predict, also a particle at any distance whose two-body orbit about the BH
(unsoftened, the BH's mass; the particle moving inward) would reach f_acc r_acc before the
coming step ends (``fall_time``): it would be swallowed unchecked at the next check, and
until then the substeps would integrate its fall toward the BH's softening, where the
fast forces grow faster than the substep shrinks (thesis_sink, N = 2000, S at alpha_E =
100 with the fallback: one such fall in one step at t = 519.4 moved e_tot + e_acc_cum -
e_fb_cum by 2.6e-5 E_unit, 3x any other step of the late phase; 2026-12-18). Taken at
the step's start instead, it leaves with its energy at a synchronised state as every
other swallow does (the same run at 7b07a42 with it: largest late change between two
diagnostics rows 2.6e-6, the steps within 1.5%; docs/thesis-reproduction.md).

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


@nb.njit(cache=True)
def _x_minus_sin(x):
    """x - sin x without the cancellation of the difference at small x (its series)."""
    if abs(x) > 0.25:
        return x - math.sin(x)
    x2, term, out = x * x, x, 0.0
    for k in range(1, 8):                      # x^3 / 3! - x^5 / 5! + ... to x^15
        term *= x2 / ((2 * k) * (2 * k + 1))
        out += term if k % 2 == 1 else -term
    return out


@nb.njit(cache=True)
def _sinh_minus_x(x):
    """sinh x - x, likewise."""
    if abs(x) > 0.25:
        return math.sinh(x) - x
    x2, term, out = x * x, x, 0.0
    for k in range(1, 8):
        term *= x2 / ((2 * k) * (2 * k + 1))
        out += term
    return out


@nb.njit(cache=True)
def _time_from_periapsis(x, e, j2, mu):
    """Time a two-body orbit of specific energy e and squared specific angular momentum
    j2 (G M = mu) takes from periapsis to radius x: Kepler's equation for the ellipse
    (eccentric anomaly E: t = sqrt(a^3 / mu) (E - ecc sin E)) and its hyperbolic form
    (t = sqrt(a^3 / mu) (ecc sinh F - F)), Murray & Dermott 1999, Solar System Dynamics,
    sec. 2.4, and Battin 1999, sec. 4.5; Barker's equation for the parabola (e = 0 to
    1e-14 of mu / x), in x - q so that a radial orbit needs no division: t = sqrt(2 / mu)
    (q sqrt(x - q) + (x - q)^1.5 / 3). Near the parabola each term that cancels is taken
    in a form that does not: 1 - ecc = -2 e j2 / (mu^2 (1 + ecc)), the anomaly from the
    half-angle form, E - sin E and sinh F - F from their series (tests/unit/test_sink.py:
    within 1e-10 of an integration of the orbit on every branch, 1e-11 from the parabola
    on either side included)."""
    s = 2.0 * e * j2 / (mu * mu)               # ecc^2 - 1
    ecc = math.sqrt(max(1.0 + s, 0.0))
    if abs(e) * x < 1e-14 * mu:
        q = j2 / (2.0 * mu)
        dx = max(x - q, 0.0)
        return math.sqrt(2.0 / mu) * (q * math.sqrt(dx) + dx * math.sqrt(dx) / 3.0)
    x_a = 2.0 * abs(e) * x / mu                # x / a
    if e < 0.0:
        om = -s / (1.0 + ecc)                   # 1 - ecc
        if ecc == 0.0:
            return 0.0                          # a circle: it is at its periapsis
        half = min(max(0.5 * (x_a - om) / ecc, 0.0), 1.0)   # (1 - cos E) / 2
        big_e = 2.0 * math.asin(math.sqrt(half))
        a = mu / (2.0 * abs(e))
        return math.sqrt(a * a * a / mu) * (om * big_e + ecc * _x_minus_sin(big_e))
    em1 = s / (1.0 + ecc)                       # ecc - 1
    half = max(0.5 * (x_a - em1) / ecc, 0.0)    # (cosh F - 1) / 2
    f = 2.0 * math.asinh(math.sqrt(half))
    a = mu / (2.0 * e)
    return math.sqrt(a * a * a / mu) * (em1 * math.sinh(f) + _sinh_minus_x(f))


@nb.njit(cache=True)
def fall_time(dx, dv, mu, r_in):
    """Time until a particle at dx, dv relative to a point mass (G M = mu) crosses
    radius r_in on its two-body orbit; inf when it never does (periapsis >= r_in, or
    moving outward: a bound orbit outward comes back only after its apoapsis, which a
    particle that close and that bound has been swallowed long before), 0 when it is
    inside already. The periapsis in the form without cancellation, q = j^2 / (mu +
    sqrt(mu^2 + 2 e j^2)); the time is the difference of two times from periapsis."""
    r = math.sqrt(dx[0] * dx[0] + dx[1] * dx[1] + dx[2] * dx[2])
    if r <= r_in:
        return 0.0
    rdot = dx[0] * dv[0] + dx[1] * dv[1] + dx[2] * dv[2]
    if rdot >= 0.0:
        return math.inf
    v2 = dv[0] * dv[0] + dv[1] * dv[1] + dv[2] * dv[2]
    e = 0.5 * v2 - mu / r
    jx = dx[1] * dv[2] - dx[2] * dv[1]
    jy = dx[2] * dv[0] - dx[0] * dv[2]
    jz = dx[0] * dv[1] - dx[1] * dv[0]
    j2 = jx * jx + jy * jy + jz * jz
    q = j2 / (mu + math.sqrt(max(mu * mu + 2.0 * e * j2, 0.0)))
    if q >= r_in:
        return math.inf
    return max(_time_from_periapsis(r, e, j2, mu) - _time_from_periapsis(r_in, e, j2, mu),
               0.0)


@nb.njit(cache=True)
def _plunging(pos, vel, x_bh, v_bh, mu, r_in, horizon, out):
    """out[i]: particle i crosses r_in within ``horizon`` on its two-body orbit about the
    BH (``fall_time``). A particle farther than r_in + v_in horizon, with v_in its speed
    at r_in by energy conservation (the largest speed of its fall), cannot and is not
    solved for."""
    dx = np.empty(3)
    dv = np.empty(3)
    for i in range(pos.shape[0]):
        for k in range(3):
            dx[k] = pos[i, k] - x_bh[k]
            dv[k] = vel[i, k] - v_bh[k]
        r = math.sqrt(dx[0] * dx[0] + dx[1] * dx[1] + dx[2] * dx[2])
        v2 = dv[0] * dv[0] + dv[1] * dv[1] + dv[2] * dv[2]
        v_in = math.sqrt(v2 + 2.0 * mu * max(1.0 / r_in - 1.0 / r, 0.0))
        if r - r_in > v_in * horizon:
            out[i] = False
            continue
        out[i] = fall_time(dx, dv, mu, r_in) < horizon


def select_accreted(pos, vel, d2, ibh, pm_mass, pm_pos, pm_vel, r_acc, f_acc,
                    horizon=0.0):
    """Indices of the gas the BH (point mass ibh) swallows, nearest first (module
    docstring: BBP95's checks, and with ``horizon`` > 0 the plunges that would cross
    f_acc r_acc within it, wherever they are); ``d2``: each particle's |x - x_BH|^2.
    G = 1."""
    take = np.zeros(pos.shape[0], np.bool_)
    if horizon > 0.0:
        _plunging(pos, vel, pm_pos[ibh], pm_vel[ibh], float(pm_mass[ibh]),
                  f_acc * r_acc, horizon, take)
    cand = np.flatnonzero(d2 < r_acc * r_acc)
    if cand.size:
        m_bh, x_bh, v_bh = pm_mass[ibh], pm_pos[ibh], pm_vel[ibh]
        d = np.sqrt(d2[cand])
        dx, dv = pos[cand] - x_bh, vel[cand] - v_bh
        with np.errstate(divide="ignore"):
            e = 0.5 * (dv * dv).sum(axis=1) - m_bh / d
        j = np.cross(dx, dv)
        ok = (e < 0.0) & ((j * j).sum(axis=1) < m_bh * r_acc)
        for k in range(pm_mass.shape[0]):
            if k == ibh:
                continue
            dk = pos[cand] - pm_pos[k]
            vk = vel[cand] - pm_vel[k]
            e_k = 0.5 * (vk * vk).sum(axis=1) - pm_mass[k] / np.sqrt((dk * dk).sum(axis=1))
            ok &= e < e_k
        ok |= d < f_acc * r_acc
        take[cand[ok]] = True
    out = np.flatnonzero(take)
    return out[np.argsort(d2[out], kind="stable")]


class Sink(Stage):
    """The BH swallows the gas that falls into its accretion radius (module docstring)."""

    name = "bh.sink"
    level = "slow"

    def __init__(self, acc, bh, hydro, self_gravity: bool, average: bool):
        self.r_acc = acc.accretion_radius(bh)
        self.f_acc = acc.f_acc
        self.predict = bool(acc.predict)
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
                "BH and j < sqrt(G M r_acc)"
                + ("; and what would fall inside f_acc r_acc within the coming step"
                   if self.predict else "") + "; mass, momentum and spin to the BH")

    def references(self) -> tuple[str, ...]:
        return ("Bate, Bonnell & Price 1995, MNRAS 277, 362, sec. 2.3 (accretion checks)",
                "Price et al. 2018, PASA 35, e031, sec. 2.8.2 (Phantom's sink particles)")

    # no forces of its own to bring up to date after a swallow
    LOCAL_REMOVAL = True

    def accrete(self, gas, points, run, dt: float, dt_next: float = 0.0):
        """Swallow what the checks select (with accretion.predict, also what would plunge
        inside f_acc r_acc within ``dt_next``, the coming step): the BH takes mass,
        momentum and spin, the run's ledgers the energy (module docstring); returns the
        swallowed indices."""
        ibh = points.index("bh")
        pm_m, pm_x, pm_v = points.masses(), points.positions(), points.velocities()
        if self._d2 is None or self._d2.shape[0] != gas.n:
            self._d2 = np.empty(gas.n)
        distances2(gas.pos, pm_x[ibh], self._d2)
        idx = select_accreted(gas.pos, gas.vel, self._d2, ibh, pm_m, pm_x, pm_v,
                              self.r_acc, self.f_acc,
                              horizon=dt_next if self.predict else 0.0)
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

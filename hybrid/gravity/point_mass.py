"""Gas <-> point-mass gravity: the coupling forces of the Bridge (Fujii et al. 2007, PASJ 59,
1095), softened the same way both ways.

Point mass k (mass M_k, softening eps_k) acts on gas particle i as a mass spread by the SPH
kernel with h = eps_k (Price & Monaghan 2007 sec. 2; hybrid.kernels):

    a_i = -G M_k F(r_ik, eps_k) (x_i - x_k),     phi_i = -G M_k P(r_ik, eps_k),

Newtonian beyond r = 2 eps_k, and gas particle i pulls k back with -m_i / M_k times that, so
the pair forces are equal and opposite and the coupling conserves momentum to round-off.
The softening belongs to the point mass only (not to the gas h), so the coupling energy
E_c = -G sum_i sum_k m_i M_k P(r_ik, eps_k) is a function of positions alone and the split
conserves it to the order of the step (no grad-h terms). eps_k = 0 is unsoftened.

StarSmasher (cpu_grav.f, the code of the thesis's runs) treats the BH as one more particle
of smoothing length eps_k (its hco, 1 Rsun) and averages both softenings for every pair:

    a_i = -G M_k 1/2 [F(r, eps_k) + F(r, h_i)] (x_i - x_k),   phi_i = -G M_k 1/2 [P(r, eps_k) + P(r, h_i)]

(gravity.point_mass_softening = "average"): gas with h_i << eps_k near the BH feels about
half its softened pull plus half the Newtonian one. The energy then depends on h_i too, and
the matching grad-h term, M_k dphi/dh(r_ik, h_i) in zeta_i (Price & Monaghan 2007 eq. 27,
as StarSmasher's bonetsumwithzeta sums the BH with the gas neighbours), is added to the
density pass's zeta (hybrid.sph.density.point_mass_zeta), so the hydro force pass carries it.

The sums over gas run in fixed-size chunks, in parallel; the per-chunk partial forces on the
point masses are added in chunk order afterwards, so the result does not depend on the
number of threads.
"""
from __future__ import annotations

import math

import numba as nb
import numpy as np

from hybrid.kernels import force_factor, potential_factor
from hybrid.parallel import POINT_MASS_CHUNK, add_item_sums

__all__ = ["point_mass_forces", "rebase_point_mass_forces", "pair_factors", "point_mass_timestep",
           "point_mass_timesteps", "starsmasher_timesteps"]


@nb.njit(cache=True, inline="always")
def _separation(pos, i, pm_pos, k):
    """x_i - x_k and its length."""
    dx = pos[i, 0] - pm_pos[k, 0]
    dy = pos[i, 1] - pm_pos[k, 1]
    dz = pos[i, 2] - pm_pos[k, 2]
    return dx, dy, dz, math.sqrt(dx * dx + dy * dy + dz * dz)


@nb.njit(cache=True, inline="always")
def pair_factors(r, eps, h_i, average, kid):
    """(F, P) of one gas particle - point mass pair: the point mass's own softening eps,
    or with ``average`` the mean of eps's and the gas particle's h_i's (StarSmasher's
    cpu_grav.f: every pair averages both softenings; eps = 0 counts as Newtonian)."""
    if eps > 0.0:
        f = force_factor(r, eps, kid)
        p = potential_factor(r, eps, kid)
    else:
        # unsoftened; a gas particle exactly on the point mass feels nothing
        f = 1.0 / (r * r * r) if r > 0.0 else 0.0
        p = 1.0 / r if r > 0.0 else 0.0
    if average:
        f = 0.5 * (f + force_factor(r, h_i, kid))
        p = 0.5 * (p + potential_factor(r, h_i, kid))
    return f, p


@nb.njit(cache=True, parallel=True)
def _forces(pos, mass, h, average, pm_pos, pm_mass, pm_soft, kid, acc, pot, part_acc,
            part_e):
    n = pos.shape[0]
    npm = pm_pos.shape[0]
    nchunk = part_acc.shape[0]
    for c in nb.prange(nchunk):
        for k in range(npm):
            part_acc[c, k, 0] = 0.0
            part_acc[c, k, 1] = 0.0
            part_acc[c, k, 2] = 0.0
        part_e[c] = 0.0
        for i in range(c * POINT_MASS_CHUNK, min(n, (c + 1) * POINT_MASS_CHUNK)):
            ax = ay = az = 0.0
            phi = 0.0
            for k in range(npm):
                dx, dy, dz, r = _separation(pos, i, pm_pos, k)
                f, p = pair_factors(r, pm_soft[k], h[i], average, kid)
                ax -= pm_mass[k] * f * dx
                ay -= pm_mass[k] * f * dy
                az -= pm_mass[k] * f * dz
                phi -= pm_mass[k] * p
                part_acc[c, k, 0] += mass[i] * f * dx
                part_acc[c, k, 1] += mass[i] * f * dy
                part_acc[c, k, 2] += mass[i] * f * dz
            acc[i, 0] += ax
            acc[i, 1] += ay
            acc[i, 2] += az
            pot[i] = phi
            part_e[c] += mass[i] * phi


def point_mass_forces(pos, mass, pm_pos, pm_mass, pm_soft, kid, acc, h=None):
    """Add the point masses' softened gravity to the gas accelerations ``acc`` (in place).
    ``h``: the gas's smoothing lengths to average each pair's softening with (StarSmasher's
    form, gravity.point_mass_softening = "average"), or None for the point masses' own.

    Returns (pm_acc, pot, energy): the accelerations of the point masses due to the gas
    (n_pm, 3), the potential of the point masses at each gas particle (per unit mass) and the
    coupling energy E_c = sum_i m_i phi_i (G = 1).
    """
    n = pos.shape[0]
    pm_pos = np.ascontiguousarray(pm_pos, np.float64)
    pm_mass = np.ascontiguousarray(pm_mass, np.float64)
    pm_soft = np.ascontiguousarray(pm_soft, np.float64)
    nchunk = max(1, (n + POINT_MASS_CHUNK - 1) // POINT_MASS_CHUNK)
    part_acc = np.empty((nchunk, pm_pos.shape[0], 3))
    part_e = np.empty(nchunk)
    pot = np.empty(n)
    average = h is not None
    _forces(pos, mass, h if average else mass, average, pm_pos, pm_mass, pm_soft, int(kid),
            acc, pot, part_acc, part_e)
    # chunk order, not thread order: the same sum on any number of threads
    pm_acc = np.empty((pm_pos.shape[0], 3))
    add_item_sums(part_acc, pm_acc)
    return pm_acc, pot, float(np.sum(part_e))


@nb.njit(cache=True)
def _rebased(pos, mass, h_old, h_new, idx, pm_pos, pm_mass, pm_soft, kid, acc, pot, pm_acc):
    """The averaged coupling of the particles idx moved from h_old to h_new (the same
    positions): acc[i], pot[i] are overwritten with the new terms, pm_acc gets the
    difference of their pulls; returns the difference of their energy. Serial: the few
    particles whose density a substep summed again."""
    d_e = 0.0
    npm = pm_pos.shape[0]
    for q in range(idx.shape[0]):
        i = idx[q]
        ax = ay = az = 0.0
        phi = phi_old = 0.0
        for k in range(npm):
            dx, dy, dz, r = _separation(pos, i, pm_pos, k)
            f, p = pair_factors(r, pm_soft[k], h_new[i], True, kid)
            f0, p0 = pair_factors(r, pm_soft[k], h_old[q], True, kid)
            ax -= pm_mass[k] * f * dx
            ay -= pm_mass[k] * f * dy
            az -= pm_mass[k] * f * dz
            phi -= pm_mass[k] * p
            phi_old -= pm_mass[k] * p0
            pm_acc[k, 0] += mass[i] * (f - f0) * dx
            pm_acc[k, 1] += mass[i] * (f - f0) * dy
            pm_acc[k, 2] += mass[i] * (f - f0) * dz
        acc[i, 0] = ax
        acc[i, 1] = ay
        acc[i, 2] = az
        pot[i] = phi
        d_e += mass[i] * (phi - phi_old)
    return d_e


def rebase_point_mass_forces(pos, mass, h_old, h_new, idx, pm_pos, pm_mass, pm_soft, kid,
                             acc, pot, pm_acc):
    """The averaged coupling (``point_mass_forces`` with ``h``) of the gas particles ``idx``
    brought from their smoothing lengths ``h_old`` (one per entry of idx) to ``h_new`` (N,)
    at the same positions, in place: their rows of ``acc`` (which must hold the point
    masses' pull alone) and ``pot``, and the gas's pull ``pm_acc`` on the point masses;
    returns the change of the coupling energy. The whole sum again gives the same to
    round-off, at O(N) instead of O(len(idx))."""
    return _rebased(pos, mass, np.ascontiguousarray(h_old, np.float64), h_new,
                    np.ascontiguousarray(idx, np.int64),
                    np.ascontiguousarray(pm_pos, np.float64),
                    np.ascontiguousarray(pm_mass, np.float64),
                    np.ascontiguousarray(pm_soft, np.float64), int(kid), acc, pot, pm_acc)


@nb.njit(cache=True, parallel=True)
def _timesteps(pos, vel, pm_pos, pm_vel, pm_mass, pm_soft, kid, out):
    npm = pm_pos.shape[0]
    for i in nb.prange(pos.shape[0]):
        best = np.inf
        for k in range(npm):
            _, _, _, r = _separation(pos, i, pm_pos, k)
            eps = pm_soft[k]
            # inside the softening the field varies on the scale eps, not r
            r_eff = max(r, eps)
            if r_eff <= 0.0:
                continue
            vx = vel[i, 0] - pm_vel[k, 0]
            vy = vel[i, 1] - pm_vel[k, 1]
            vz = vel[i, 2] - pm_vel[k, 2]
            v = math.sqrt(vx * vx + vy * vy + vz * vz)
            if v > 0.0:
                best = min(best, r_eff / v)
            f = force_factor(r_eff, eps, kid) if eps > 0.0 else 1.0 / (r_eff * r_eff * r_eff)
            a = pm_mass[k] * f * r_eff
            if a > 0.0:
                best = min(best, math.sqrt(r_eff / a))
        out[i] = best


def point_mass_timesteps(pos, vel, pm_pos, pm_vel, pm_mass, pm_soft, kid) -> np.ndarray:
    """Proximity limits per gas particle (StarSmasher's dt5 and dt6): the smallest over the
    point masses k of r_ik / |v_ik| and sqrt(r_ik / a_ik), a_ik = G M_k / r_ik^2 softened,
    with r_ik no smaller than eps_k. Multiply by the Courant factor."""
    out = np.empty(pos.shape[0])
    _timesteps(pos, vel, np.ascontiguousarray(pm_pos, np.float64),
               np.ascontiguousarray(pm_vel, np.float64),
               np.ascontiguousarray(pm_mass, np.float64),
               np.ascontiguousarray(pm_soft, np.float64), int(kid), out)
    return out


def point_mass_timestep(pos, vel, pm_pos, pm_vel, pm_mass, pm_soft, kid) -> float:
    """The smallest of point_mass_timesteps (inf without gas)."""
    dt = point_mass_timesteps(pos, vel, pm_pos, pm_vel, pm_mass, pm_soft, kid)
    return float(dt.min()) if dt.size else math.inf



@nb.njit(cache=True, parallel=True)
def _starsmasher_timesteps(pos, vel, acc, pm_pos, pm_vel, pm_acc, pm_soft, pm_mass, cn5, cn6,
                           cn7, dynamical, out):
    npm = pm_pos.shape[0]
    for i in nb.prange(pos.shape[0]):
        best = np.inf
        for k in range(npm):
            _, _, _, d = _separation(pos, i, pm_pos, k)
            r = math.sqrt(d * d + cn7 * pm_soft[k] * pm_soft[k])
            vx = vel[i, 0] - pm_vel[k, 0]
            vy = vel[i, 1] - pm_vel[k, 1]
            vz = vel[i, 2] - pm_vel[k, 2]
            ax = acc[i, 0] - pm_acc[k, 0]
            ay = acc[i, 1] - pm_acc[k, 1]
            az = acc[i, 2] - pm_acc[k, 2]
            v = math.sqrt(vx * vx + vy * vy + vz * vz)
            a = math.sqrt(ax * ax + ay * ay + az * az)
            rate = v / (cn5 * r) + math.sqrt(a / r) / cn6 if r > 0.0 else 0.0
            if rate > 0.0:
                best = min(best, 1.0 / rate)
            if dynamical and pm_mass[k] > 0.0:
                best = min(best, cn6 * math.sqrt(r * r * r / pm_mass[k]))
        out[i] = best


def starsmasher_timesteps(pos, vel, acc, pm_pos, pm_vel, pm_acc, pm_soft, cn5, cn6, cn7,
                          pm_mass=None, dynamical=False):
    """StarSmasher's step limit of a compact object (tstep.f, dt_co) as a limit per gas
    particle j: 1 / (1/dt5 + 1/dt6), dt5 = cn5 r / v, dt6 = cn6 (r / a)^(1/2), with
    r = (d^2 + cn7 eps_k^2)^(1/2) (eps_k the point mass's softening, StarSmasher's hco),
    v and a the particle's velocity and acceleration relative to the point mass's; the
    smallest over the point masses (inf where v = a = 0). Not multiplied by a Courant
    factor: cn5 and cn6 are StarSmasher's own.

    With ``dynamical`` (timestep.dynamical_limit) each point mass k's limit is also at most
    cn6 (r^3 / G M_k)^(1/2), the time scale of its well at r whatever the net acceleration
    (``pm_mass`` then required): tstep.f's dt6 takes a, which is small in gas that pressure
    holds up in the well, and sees that gas's stiffness no more (an atmosphere bound to the
    BH: docs/log/2026-12-22-averaged-softening.md). An addition of ours, not tstep.f's."""
    out = np.empty(pos.shape[0])
    f = lambda a: np.ascontiguousarray(a, np.float64)  # noqa: E731
    if dynamical and pm_mass is None:
        raise ValueError("starsmasher_timesteps: dynamical needs pm_mass")
    mass = f(pm_mass) if pm_mass is not None else np.zeros(len(pm_soft))
    _starsmasher_timesteps(f(pos), f(vel), f(acc), f(pm_pos), f(pm_vel), f(pm_acc),
                           f(pm_soft), mass, float(cn5), float(cn6), float(cn7),
                           bool(dynamical), out)
    return out

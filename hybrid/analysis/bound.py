"""Which gas is bound to the black hole, to the stellar remnant, or to neither.

Following Kremer et al. (2022, ApJ 933, 203, sec. 2.2) and the StarSmasher practice they
build on (Lombardi et al. 2006, ApJ 640, 441): each gas particle's specific orbital energy
is taken relative to the BH,

    e_bh,i = |v_i - v_bh|^2 / 2 - G M_bh / |x_i - x_bh|,

and relative to the remnant, a point of mass M_s at the remnant's centre of mass (x_s, v_s),

    e_s,i = |v_i - v_s|^2 / 2 - G M_s / |x_i - x_s|.

A particle with e_bh < 0 and e_bh < e_s is bound to the BH; otherwise one with e_s < 0 is
bound to the remnant; the rest is unbound. M_s, x_s and v_s are those of the particles bound
to the remnant, so the classification is iterated from "all gas is the remnant" until the
remnant's membership stops changing. Internal energy is left out (mechanical energy only, as
Kremer et al.); ``include_internal=True`` adds u_i to both energies.
"""
from __future__ import annotations

from dataclasses import dataclass

import numpy as np

__all__ = ["BoundMass", "classify_bound", "remnant_centre", "UNBOUND", "BOUND_BH",
           "BOUND_STAR"]

UNBOUND, BOUND_BH, BOUND_STAR = 0, 1, 2


@dataclass
class BoundMass:
    """Result of :func:`classify_bound` (code units)."""

    label: np.ndarray          # per particle: UNBOUND, BOUND_BH or BOUND_STAR
    m_bound_bh: float
    m_bound_star: float
    m_unbound: float
    remnant_pos: np.ndarray    # centre of mass of the remnant (3,), NaN when there is none
    remnant_vel: np.ndarray
    iterations: int


def classify_bound(pos, vel, mass, bh_pos, bh_vel, bh_mass, u=None, *, core=None,
                   include_internal: bool = False, max_iter: int = 100) -> BoundMass:
    """Split the gas into bound to the BH, bound to the remnant, and unbound (module doc).

    ``core = (m_c, x_c, v_c)``: a point-mass stellar core, always part of the remnant (its
    mass and centre of mass); the returned masses count gas only."""
    m_c, x_c, v_c = (0.0, np.zeros(3), np.zeros(3)) if core is None else (
        float(core[0]), np.asarray(core[1], float), np.asarray(core[2], float))
    pos = np.asarray(pos, float)
    vel = np.asarray(vel, float)
    mass = np.asarray(mass, float)
    extra = np.asarray(u, float) if (include_internal and u is not None) else 0.0
    dx = pos - np.asarray(bh_pos, float)
    dv = vel - np.asarray(bh_vel, float)
    r_bh = np.sqrt(np.einsum("ij,ij->i", dx, dx))
    e_bh = 0.5 * np.einsum("ij,ij->i", dv, dv) - bh_mass / np.maximum(r_bh, 1e-300) + extra
    star = np.ones(len(mass), bool)
    label = np.zeros(len(mass), np.int8)
    it = 0
    x_s = v_s = np.full(3, np.nan)
    for it in range(1, max_iter + 1):
        m_s = mass[star].sum() + m_c
        if m_s <= 0.0:
            e_s = np.full(len(mass), np.inf)
            x_s = v_s = np.full(3, np.nan)
        else:
            x_s = ((mass[star, None] * pos[star]).sum(axis=0) + m_c * x_c) / m_s
            v_s = ((mass[star, None] * vel[star]).sum(axis=0) + m_c * v_c) / m_s
            d = pos - x_s
            w = vel - v_s
            r_s = np.sqrt(np.einsum("ij,ij->i", d, d))
            e_s = 0.5 * np.einsum("ij,ij->i", w, w) - m_s / np.maximum(r_s, 1e-300) + extra
        to_bh = (e_bh < 0.0) & (e_bh < e_s)
        new_star = (e_s < 0.0) & ~to_bh
        label = np.where(to_bh, BOUND_BH, np.where(new_star, BOUND_STAR, UNBOUND)).astype(np.int8)
        if np.array_equal(new_star, star):
            break
        star = new_star
    m_bh = float(mass[label == BOUND_BH].sum())
    m_st = float(mass[label == BOUND_STAR].sum())
    return BoundMass(label=label, m_bound_bh=m_bh, m_bound_star=m_st,
                     m_unbound=float(mass.sum()) - m_bh - m_st,
                     remnant_pos=np.asarray(x_s, float), remnant_vel=np.asarray(v_s, float),
                     iterations=it)


def remnant_centre(rho, pot_self, pot_points) -> int:
    """Index of the gas particle that marks the remnant's centre: the densest one among those
    whose own gas's potential is deeper than the point masses' (pot_self < pot_points, both
    per unit mass, <= 0), so that gas piled up in the BH's well (denser than the remnant's
    core once enough of it is captured) is not taken for the star. The densest particle
    overall when none qualifies (no self-gravity, or the star is gone)."""
    rho = np.asarray(rho)
    own = np.asarray(pot_self) < np.asarray(pot_points)
    if not own.any():
        return int(np.argmax(rho))
    idx = np.flatnonzero(own)
    return int(idx[np.argmax(rho[idx])])

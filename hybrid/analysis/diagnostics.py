"""The diagnostics row of a run's current state (one row of diagnostics.csv; columns in
hybrid.io.diagnostics.COLUMNS, code units).

* energies: e_kin (gas and point masses), e_int (sum m u), e_pot (the point masses' mutual
  energy from REBOUND, plus every stage's energy: self-gravity, gas <-> point-mass
  coupling), e_tot = e_kin + e_pot + e_int, and the injected-energy ledger e_fb_cum (so
  e_tot - e_fb_cum is what a run conserves), and the sink's ledgers e_acc_cum, m_acc_cum,
  n_acc (the energy, mass and number of swallowed particles: e_tot + e_acc_cum - e_fb_cum is
  conserved with a sink, hybrid.bh.sink);
* momentum px, py, pz and the z angular momentum lz of gas, point masses and the BH's spin
  (bh_sx, bh_sy, bh_sz: the angular momentum the sink took in about the BH);
* the BH's mass and track (bh_x, bh_y, bh_z) and, with gas, the remnant: sep_core (BH to
  the point-mass core, or to the remnant's densest gas particle, hybrid.analysis.bound.
  remnant_centre) and the bound-mass split m_bound_bh, m_bound_star, m_unbound (Kremer et
  al. 2022, ApJ 933, 203, sec. 2.2; hybrid.analysis.bound) with the remnant's centre of mass
  (rem_x, rem_y, rem_z); for a point-mass star, sep_core is the BH-star distance;
* the step: t, dt, steps, n_sub (coupling substeps of the last step), n_fast (fast
  particles of the Bridge's split).
"""
from __future__ import annotations

import numpy as np

from hybrid.analysis.bound import classify_bound, remnant_centre
from hybrid.io.diagnostics import COLUMNS

__all__ = ["diagnostics_row", "conserved_energy"]


def diagnostics_row(run, points=None, stages=(), coupling=None, split=None) -> dict:
    """The row for the state of ``run`` (hybrid.state.RunState, with its gas or None).

    ``points``: hybrid.nbody.PointMasses or None; ``stages``: the run's stages (their
    ``energy`` and ``columns``); ``coupling``: the gas <-> point-mass stage (its potential
    at the gas marks the remnant's centre); ``split``: the Bridge's SplitState (n_fast)."""
    gas = run.gas
    row = {c: 0.0 for c in COLUMNS}
    row.update(t=run.t, dt=run.dt, n_sub=run.n_sub, steps=run.steps, e_fb_cum=run.e_fb_cum,
               e_acc_cum=run.e_acc_cum, m_acc_cum=run.m_acc_cum, n_acc=run.n_acc,
               bh_sx=run.bh_spin_x, bh_sy=run.bh_spin_y, bh_sz=run.bh_spin_z)
    p = np.zeros(3)
    # the BH's spin (the orbital angular momentum of the gas it swallowed, hybrid.bh.sink)
    # belongs to the balance: lz of gas and point masses alone drops at each swallow
    lz = run.bh_spin_z
    e_kin = e_pot = 0.0
    if points is not None:
        m, x, v = points.masses(), points.positions(), points.velocities()
        e_kin_pm = points.kinetic_energy()
        e_kin += e_kin_pm
        e_pot += points.energy() - e_kin_pm
        p += (m[:, None] * v).sum(axis=0)
        lz += float(np.sum(m * (x[:, 0] * v[:, 1] - x[:, 1] * v[:, 0])))
        ibh = points.index("bh")
        if ibh >= 0:
            row["bh_mass"] = m[ibh]
            row.update(bh_x=x[ibh, 0], bh_y=x[ibh, 1], bh_z=x[ibh, 2])
            istar = points.index("star")
            if istar >= 0:
                row["sep_core"] = float(np.linalg.norm(x[istar] - x[ibh]))
                row.update(rem_x=x[istar, 0], rem_y=x[istar, 1], rem_z=x[istar, 2])
            elif gas is not None:
                ic = points.index("core")
                core = None if ic < 0 else (m[ic], x[ic], v[ic])
                _remnant_columns(row, gas, coupling, m[ibh], x[ibh], v[ibh], core)
    if gas is not None:
        e_kin += gas.kinetic_energy()
        row["e_int"] = gas.internal_energy()
        row["n_fast"] = 0 if split is None else int(np.count_nonzero(split.fast))
        for stage in stages:
            e_pot += stage.energy(gas, points)
        p += (gas.mass[:, None] * gas.vel).sum(axis=0)
        lz += float(np.sum(gas.mass * (gas.pos[:, 0] * gas.vel[:, 1]
                                       - gas.pos[:, 1] * gas.vel[:, 0])))
    for stage in stages:
        stage.columns(gas, points, row)
    row.update(e_kin=e_kin, e_pot=e_pot, e_tot=e_kin + e_pot + row["e_int"], px=p[0],
               py=p[1], pz=p[2], lz=lz)
    return row


def conserved_energy_direct(sim) -> float:
    """The conserved energy of ``sim``'s current state (e_tot + e_acc_cum - e_fb_cum) with
    the self-gravity's E_pot summed directly (hybrid.gravity.direct) instead of taken from a
    walk, so that a change of it between two states is the dynamics' error and not a
    walk's potential error (the accuracy benchmarks continue a checkpoint and compare)."""
    from hybrid.gravity.direct import direct_gravity

    e = float(conserved_energy(sim.measure()))
    if sim.gravity is None:
        return e
    g = sim.gas
    _, pot = direct_gravity(g.pos, g.mass, g.h, sim.gravity.kid)
    return e - sim.gravity.energy(g, sim.points) + 0.5 * float(g.mass @ pot)


def conserved_energy(d: dict) -> np.ndarray:
    """e_tot + e_acc_cum - e_fb_cum of diagnostics columns ``d``: what a run conserves, the
    energy with the ledgers of what the sink took out and the feedback put in
    (hybrid.state.RunState); columns a file lacks count as 0."""
    e = np.array(d["e_tot"], dtype=np.float64)
    if "e_acc_cum" in d:
        e = e + d["e_acc_cum"]
    if "e_fb_cum" in d:
        e = e - d["e_fb_cum"]
    return e


def _remnant_columns(row: dict, gas, coupling, m_bh: float, x_bh, v_bh, core=None) -> None:
    """sep_core (BH to the point-mass core, or else to the remnant's densest gas particle),
    the bound masses and the remnant's centre of mass."""
    if core is not None:
        centre = core[1]
    else:
        pot_pm = coupling.pot if coupling is not None else np.zeros(gas.n)
        centre = gas.pos[remnant_centre(gas.rho, gas.pot, pot_pm)]
    row["sep_core"] = float(np.linalg.norm(centre - x_bh))
    b = classify_bound(gas.pos, gas.vel, gas.mass, x_bh, v_bh, m_bh, core=core)
    row.update(m_bound_bh=b.m_bound_bh, m_bound_star=b.m_bound_star,
               m_unbound=b.m_unbound, rem_x=b.remnant_pos[0], rem_y=b.remnant_pos[1],
               rem_z=b.remnant_pos[2])

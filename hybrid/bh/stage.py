"""The accretion-feedback stage on the BH: at every full force evaluation, the gas state at
the BH, its accretion rate and feedback luminosity (hybrid.bh.rates; Seitanakis 2019, eqs.
2.14-2.16), and the heating du_fb,i/dt of the gas it is shared among (the model of
``accretion.model``, hybrid.bh.feedback; eqs. 2.17-2.20), added to du/dt (eq. 2.21).

Level: slow. The heating is computed with the hydro and self-gravity at each full force
evaluation and kicked with them at the ends of the step (KDK), so over a step of dt the gas
receives exactly dt/2 (D_0 + D_1), D = sum_i m_i du_fb,i/dt at the two ends, and the ledger
e_fb_cum books the same trapezoid (``end_step``): e_tot - e_fb_cum is conserved to the
order of the scheme. It is not on the coupling substeps because what it depends on changes
on the slow scale: with alpha = 100 Mdot_BH is the Eddington rate whenever a kernel contains
the BH (constant), and the heating per step is a small fraction of u (its own step limit,
``timesteps``, holds it below sph.courant u_i).

The heating can only be deposited where the model's set has gas: when Edot_fb > 0 but the
set is empty (S or T with a kernel reaching the BH from beyond R_fb), the thesis deposits
nothing (accretion.fallback = "none", the default): edot_fb_deposited = 0 and the ledger
books nothing (the energy leaves the system unseen, and e_tot - e_fb_cum stays conserved);
the diagnostics show it as edot_fb > edot_fb_deposited. With a sink that swallows the gas
nearest the BH this happens often (thesis_sink, N = 2000, alpha_E = 100, t = 215..800: in
11% of S's and 13% of T's diagnostics rows, docs/thesis-reproduction.md), and the slope of
e_tot then falls 10-12% short of Edot_fb. accretion.fallback = "PK" shares the energy among
the particles whose kernel contains the BH instead (eq. 2.17's weights, never empty while a
Bondi-Hoyle rate is non-zero, since rho_BH > 0 needs such a particle); n_fb still counts
the model's own set.

Point masses (the BH, a star's core) are REBOUND particles, never in the gas arrays, so
they are in none of the sums (the thesis's loops stop at ntot - 1 for the same reason).
"""
from __future__ import annotations

from dataclasses import dataclass

import numpy as np

from hybrid.bh.rates import (bondi_hoyle_rate, distances2, eddington_rate,
                             feedback_luminosity, gas_at_bh, GasAtBH)
from hybrid.bh.feedback import pk
from hybrid.scene import SPHParams
from hybrid.stage import Stage

__all__ = ["AccretionFeedback", "FeedbackSettings", "deposit"]


@dataclass(frozen=True)
class FeedbackSettings:
    """What a model's ``weights`` needs beyond the gas: R_fb (S, S_thesis, T) and the BH's
    neighbour number (K)."""

    r_fb: float
    k_neighbours: int


def deposit(edot: float, w: np.ndarray, mass: np.ndarray, out: np.ndarray) -> float:
    """du_fb,i/dt = Edot_fb w_i / sum_j m_j w_j into out (eq. 2.20 by construction); zero
    everywhere when Edot_fb = 0 or no particle has weight. Returns sum_i m_i du_fb,i/dt
    as deposited (what the particles received)."""
    norm = float(np.dot(mass, w))
    if edot > 0.0 and norm > 0.0:
        np.multiply(w, edot / norm, out=out)
        return float(np.dot(mass, out))
    out[:] = 0.0
    return 0.0


class AccretionFeedback(Stage):
    """Bondi-Hoyle accretion capped at Eddington, its feedback energy shared by ``model``
    (a module of hybrid.bh.feedback)."""

    level = "slow"
    TIMESTEP_DOC = "feedback heating C u / du_fb"
    # the ledger's trapezoid takes the deposition of the step's start from the compute
    # before (end_step), and the columns show the last compute's rates
    SCALARS = ("deposited", "_deposited_start", "mdot_bondi", "mdot_edd", "mdot_bh",
               "edot_fb", "n_fb")

    def __init__(self, scene, units, model, kid: int, sink=None):
        acc = scene.accretion
        # accretion.rate = "sink": the sink stage (hybrid.bh.sink) whose swallowed mass per
        # step is the rate (it acts between steps: its mdot is the mass that fell in over the
        # step before, and powers this step's heating)
        self.sink = sink if acc.rate == "sink" else None
        self.p = acc
        self.model = model
        self.name = f"bh.accretion.{model.NAME}"
        self.units = units
        self.kid = int(kid)
        sph = scene.sph if scene.sph is not None else SPHParams()
        self.courant = sph.courant
        k = acc.k_neighbours if acc.k_neighbours > 0 else sph.n_neighbours
        self.settings = FeedbackSettings(r_fb=acc.r_fb, k_neighbours=int(k))
        # PK's set is PK's own: a fallback to it changes nothing
        self._fallback = acc.fallback == "PK" and model.NAME != "PK"
        self.gas_state = GasAtBH()
        self.mdot_bondi = self.mdot_edd = self.mdot_bh = 0.0
        self.edot_fb = self.deposited = 0.0
        self.n_fb = 0
        self._deposited_start = None   # D at the start of the step (the previous compute)
        self._d2 = self._w = None

    def describe(self) -> str:
        p = self.p
        what = {"PK": "the particles whose kernel contains the BH",
                "S": f"the gas within R_fb = {p.r_fb:g} Rsun, by W(d, R_fb/2)",
                "S_thesis": f"the gas within R_fb = {p.r_fb:g} Rsun, by W(d, R_fb/2) / h^3",
                "T": f"the gas within R_fb = {p.r_fb:g} Rsun, per unit mass",
                "K": f"the BH's {self.settings.k_neighbours} nearest neighbours, by "
                     "W(d, h_BH)"}[self.model.NAME]
        if self._fallback:
            what += (" (while that set is empty, the particles whose kernel contains the "
                     "BH)")
        rate = (f"Bondi-Hoyle accretion (alpha = {p.alpha_bondi:g})" if self.sink is None
                else "the sink's swallowed mass per step")
        return (f"{rate} capped at "
                f"{p.alpha_edd:g} x Eddington (eps_r = {p.eps_r:g}); feedback eps_f = "
                f"{p.eps_f:g} shared among {what}")

    def references(self) -> tuple[str, ...]:
        return ("Seitanakis 2019, senior thesis, eqs. 2.14-2.16, 2.20-2.21 (rates, sum rule)",
                self.model.REFERENCE)

    def compute(self, gas, points) -> None:
        """The rates at the current state and du_fb into gas.du_fb, added to gas.du."""
        ibh = points.index("bh")
        x_bh, v_bh = points.positions()[ibh], points.velocities()[ibh]
        m_bh = float(points.masses()[ibh])
        n = gas.n
        if self._d2 is None or self._d2.shape[0] != n:
            self._d2, self._w = np.empty(n), np.empty(n)
        d2, w, p = self._d2, self._w, self.p
        distances2(gas.pos, x_bh, d2)
        self.gas_state = g = gas_at_bh(d2, gas.vel, gas.mass, gas.h, gas.pressure, gas.rho,
                                       gas.cs, v_bh, self.kid, p.sound_speed)
        self.mdot_bondi = bondi_hoyle_rate(m_bh, g, p.alpha_bondi)
        self.mdot_edd = eddington_rate(m_bh, p.alpha_edd, p.eps_r, self.units)
        inflow = self.mdot_bondi if self.sink is None else self.sink.mdot
        self.mdot_bh = min(inflow, self.mdot_edd)
        self.edot_fb = feedback_luminosity(self.mdot_bh, p.eps_r, p.eps_f, self.units)
        self.n_fb = self.model.weights(d2, gas.h, gas.mass, self.settings, self.kid, w)
        if self._fallback and self.edot_fb > 0.0 and not np.dot(gas.mass, w) > 0.0:
            pk.weights(d2, gas.h, gas.mass, self.settings, self.kid, w)
        previous = self.deposited
        self.deposited = deposit(self.edot_fb, w, gas.mass, gas.du_fb)
        # one compute per step (the closing forces): the previous one is the step's start
        self._deposited_start = self.deposited if self._deposited_start is None else previous
        gas.du += gas.du_fb

    # a sink's swallow: the heating is taken out and shared again among the gas left
    LOCAL_REMOVAL = True

    def before_removal(self, gas, points, gone, near) -> None:
        gas.du -= gas.du_fb

    def after_removal(self, gas, points, near, keep) -> None:
        """The rates and the sharing at the new state (the hydro's densities are new), as
        the full evaluation would do: ``compute`` again."""
        self.compute(gas, points)

    # the gas state at the BH of the last compute (its diagnostics columns), as checkpoint
    # scalars: a resumed run measures what the run measured when it stopped
    _GAS_STATE = ("rho", "cs2", "vrel2", "n_kernels")

    def state(self) -> dict:
        out = super().state()
        for name in self._GAS_STATE:
            out[f"gas_{name}"] = np.asarray(getattr(self.gas_state, name))
        return out

    def restore(self, saved: dict) -> None:
        saved = dict(saved)
        # checkpoints written before 2026-12-17 do not hold the gas state: it stays zero
        # until the first compute
        fields = {name: saved.pop(f"gas_{name}") for name in self._GAS_STATE
                  if f"gas_{name}" in saved}
        super().restore(saved)
        if fields:
            self.gas_state = GasAtBH(**{k: np.asarray(v).item() for k, v in fields.items()})

    def timesteps(self, gas, points):
        """C u_i / du_fb,i for the heated particles (C = sph.courant): one step raises no
        particle's u by more than the fraction C (the hydro's du/dt limit only watches
        cooling); None while nothing is heated."""
        heated = gas.du_fb > 0.0
        if not heated.any():
            return None
        dt = np.full(gas.n, np.inf)
        dt[heated] = self.courant * gas.u[heated] / gas.du_fb[heated]
        return dt

    def end_step(self, run, dt: float) -> None:
        """Book the energy the step deposited: dt/2 (D_start + D_end) (module docstring)."""
        run.e_fb_cum += 0.5 * dt * (self._deposited_start + self.deposited)

    def columns(self, gas, points, row: dict) -> None:
        g = self.gas_state
        row.update(mdot_bondi=self.mdot_bondi, mdot_edd=self.mdot_edd, mdot_bh=self.mdot_bh,
                   edot_fb=self.edot_fb, edot_fb_deposited=self.deposited, n_fb=self.n_fb,
                   rho_bh=g.rho, cs2_bh=g.cs2, vrel2_bh=g.vrel2)

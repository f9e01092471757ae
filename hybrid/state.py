"""Simulation state: structure-of-arrays gas, plus the run's clock and counters.

:class:`GasState` holds the particles: their primary state (``PRIMARY``: positions,
velocities, masses, u, h, mean molecular weight, IDs), what the last force evaluation
derived from it (density, pressure, sound speed, grad-h terms, div v, curl v, potential),
and the slow derivatives the step carries from one end to the other (acc, du), with the
feedback heating for the snapshots. :class:`RunState` is the run's clock, counters and
energy ledger, with the gas. The scratch of the passes lives with whoever makes it: the
Bridge's split (hybrid.bridge.SplitState), a stage's per-particle arrays (``Stage.ARRAYS``,
e.g. the tree's reference accelerations), the hydro's neighbour lists and work buffers.
A checkpoint (hybrid.io.checkpoint) is all of these, with the REBOUND state.

Conventions (docs/conventions.md): float64 arrays, positions and vectors shape (N, 3), code units
(G = 1, Msun, Rsun, t_unit); ``u`` is specific internal energy, ``du_fb`` the feedback heating
rate per unit mass.
"""
from __future__ import annotations

from dataclasses import dataclass, field, fields
from typing import Optional

import numpy as np

__all__ = ["GasState", "RunState"]


@dataclass
class GasState:
    """SPH particles as arrays. Shapes: vectors (N, 3), scalars (N,)."""

    pos: np.ndarray
    vel: np.ndarray
    mass: np.ndarray
    u: np.ndarray
    h: np.ndarray
    rho: np.ndarray = None         # density of the last force evaluation
    mu: np.ndarray = None          # mean molecular weight per particle
    ids: np.ndarray = None
    # slow derivatives (hybrid.bridge): hydro and self-gravity less the fast particles' share
    # (total acceleration = acc + the split's acc_fast + the coupling stage's acc)
    acc: np.ndarray = None
    du: np.ndarray = None
    du_fb: np.ndarray = None       # du/dt from BH feedback
    # derived by the last force evaluation
    pot: np.ndarray = None         # gravitational potential per unit mass of the gas
    omega: np.ndarray = None       # grad-h correction Omega_i (Springel & Hernquist 2002)
    pressure: np.ndarray = None
    cs: np.ndarray = None
    divv: np.ndarray = None
    curlv: np.ndarray = None
    zeta: np.ndarray = None        # softening grad-h term zeta_i (Price & Monaghan 2007 eq. 27)

    def __post_init__(self):
        def f64(a):
            # own, writeable, C-contiguous float64 (numba kernels write into these)
            return np.require(a, np.float64, ["C", "W", "O"])

        self.pos = f64(self.pos).reshape(-1, 3)
        n = self.pos.shape[0]
        self.vel = f64(self.vel).reshape(n, 3)
        self.mass = f64(np.broadcast_to(self.mass, (n,)))
        self.u = f64(np.broadcast_to(self.u, (n,)))
        self.h = f64(np.broadcast_to(self.h, (n,)))
        for name in ("rho", "du", "du_fb", "pot", "omega", "pressure", "cs", "divv", "curlv",
                     "zeta"):
            a = getattr(self, name)
            setattr(self, name, np.zeros(n) if a is None else f64(np.broadcast_to(a, (n,))))
        self.mu = np.full(n, 0.62) if self.mu is None else f64(np.broadcast_to(self.mu, (n,)))
        self.acc = np.zeros((n, 3)) if self.acc is None else f64(self.acc).reshape(n, 3)
        self.ids = (np.arange(1, n + 1, dtype=np.int64) if self.ids is None
                    else np.ascontiguousarray(self.ids, dtype=np.int64))

    @property
    def n(self) -> int:
        return self.pos.shape[0]

    # The particles' own state; everything else follows from it by a force evaluation (the
    # derived fields of the last one, at the state the step's closing forces saw, are part
    # of an exact restart: GasState.arrays()).
    PRIMARY = ("pos", "vel", "mass", "u", "h", "mu", "ids")

    def kinetic_energy(self) -> float:
        """sum_i m_i v_i^2 / 2."""
        v2 = np.einsum("ij,ij->i", self.vel, self.vel)
        return float(0.5 * np.sum(self.mass * v2))

    def internal_energy(self) -> float:
        """sum_i m_i u_i."""
        return float(np.sum(self.mass * self.u))

    def reorder(self, order: np.ndarray) -> None:
        """Permute every per-particle array by ``order`` (IDs travel with the particles)."""
        for f in fields(self):
            a = getattr(self, f.name)
            setattr(self, f.name, np.ascontiguousarray(a[order]))

    def arrays(self) -> dict[str, np.ndarray]:
        return {f.name: getattr(self, f.name) for f in fields(self)}

    def copy(self) -> "GasState":
        return GasState(**{k: np.array(v) for k, v in self.arrays().items()})


@dataclass
class RunState:
    """Clock, counters and ledgers of a run: with the gas and point masses, a full restart."""

    t: float = 0.0
    steps: int = 0
    dt: float = 0.0
    n_sub: int = 1                 # coupling substeps in the last step (hybrid.driver)
    e_fb_cum: float = 0.0          # cumulative feedback energy injected [E_unit]
    # the sink's ledgers (hybrid.bh.sink): what left the gas with the swallowed particles
    e_acc_cum: float = 0.0         # energy [E_unit]: e_tot + e_acc_cum - e_fb_cum is conserved
    m_acc_cum: float = 0.0         # mass [Msun] (now in the BH's mass)
    n_acc: int = 0                 # particles
    bh_spin_x: float = 0.0         # the BH's spin: the swallowed gas's orbital angular
    bh_spin_y: float = 0.0         # momentum about it [Msun Rsun^2 / t_unit] (in the
    bh_spin_z: float = 0.0         # angular momentum balance with gas and point masses)
    n_snapshot: int = 0            # index of the next snapshot file
    next_snapshot: float = 0.0
    next_diagnostics: float = 0.0
    next_checkpoint: float = 0.0
    extra: dict = field(default_factory=dict)
    gas: Optional[GasState] = None

"""Simulation state: structure-of-arrays gas, plus the run's clock and counters.

Everything needed for an exact restart lives in :class:`RunState` (the gas arrays, the
point-mass blob from :mod:`hybrid.nbody`, time, step counters, output counters and the
cumulative energy ledger), so a checkpoint is this object written to HDF5 and nothing else.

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
    rho: np.ndarray = None
    mu: np.ndarray = None          # mean molecular weight per particle
    ids: np.ndarray = None
    # The Bridge's split (hybrid.driver): total acceleration = acc + acc_fast + acc_pm and
    # total SPH du/dt = du + du_fast. acc_fast, du_fast: the hydro pairs of the particles
    # flagged ``fast`` (near a point mass), which take the coupling substeps with acc_pm;
    # acc, du: the other pairs and the self-gravity, on the SPH step.
    acc: np.ndarray = None
    acc_fast: np.ndarray = None
    acc_pm: np.ndarray = None      # pull of the point masses
    du: np.ndarray = None
    du_fast: np.ndarray = None
    fast: np.ndarray = None        # bool (N,)
    r_switch: np.ndarray = None    # a fast particle's self-gravity switching radius (0: slow)
    du_fb: np.ndarray = None       # du/dt from BH feedback
    pot: np.ndarray = None         # gravitational potential per unit mass (gas + point masses)
    omega: np.ndarray = None       # grad-h correction Omega_i (Springel & Hernquist 2002)
    pressure: np.ndarray = None
    cs: np.ndarray = None
    divv: np.ndarray = None
    curlv: np.ndarray = None
    zeta: np.ndarray = None        # softening grad-h term zeta_i (Price & Monaghan 2007 eq. 27)
    g_ref: np.ndarray = None       # |a| of the last self-gravity pass (the tree's relative
                                   # opening criterion; 0 before the first)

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
        for name in ("rho", "du", "du_fast", "r_switch", "du_fb", "pot", "omega", "pressure", "cs", "divv", "curlv",
                     "zeta", "g_ref"):
            a = getattr(self, name)
            setattr(self, name, np.zeros(n) if a is None else f64(np.broadcast_to(a, (n,))))
        self.mu = np.full(n, 0.62) if self.mu is None else f64(np.broadcast_to(self.mu, (n,)))
        self.acc = np.zeros((n, 3)) if self.acc is None else f64(self.acc).reshape(n, 3)
        for name in ("acc_pm", "acc_fast"):
            a = getattr(self, name)
            setattr(self, name, np.zeros((n, 3)) if a is None else f64(a).reshape(n, 3))
        self.fast = (np.zeros(n, np.bool_) if self.fast is None
                     else np.array(np.broadcast_to(self.fast, (n,)), np.bool_))
        self.ids = (np.arange(1, n + 1, dtype=np.int64) if self.ids is None
                    else np.ascontiguousarray(self.ids, dtype=np.int64))

    @property
    def n(self) -> int:
        return self.pos.shape[0]

    # Arrays a restart needs; the rest are recomputed from these by one force evaluation.
    RESTART = ("pos", "vel", "mass", "u", "h", "mu", "ids", "acc", "acc_fast", "acc_pm", "du",
               "du_fast", "fast", "r_switch", "du_fb", "rho", "g_ref")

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
    dt_next: float = 0.0           # the next step and substep, chosen at the end of the last
    dt_sub_next: float = 0.0       # step with the split (hybrid.driver)
    e_fb_cum: float = 0.0          # cumulative feedback energy injected [E_unit]
    n_snapshot: int = 0            # index of the next snapshot file
    next_snapshot: float = 0.0
    next_diagnostics: float = 0.0
    next_checkpoint: float = 0.0
    extra: dict = field(default_factory=dict)
    gas: Optional[GasState] = None

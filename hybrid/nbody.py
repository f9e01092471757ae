"""Point masses on REBOUND: the only module in `hybrid` that imports rebound.

The black hole, a point-mass star (orbit-only runs), stellar-core sinks and companions all live
in one REBOUND simulation integrated with IAS15 (Rein & Spiegel 2015, MNRAS 446, 1424), in code
units (G = 1). The SPH side talks to it through arrays only: positions, velocities and masses
are read and written with REBOUND's serialisation calls, and coupling forces arrive as velocity
kicks between ``integrate`` calls (never as Python force callbacks inside IAS15, which
evaluates forces ~20 times a step and stalls on the jumps a callback would introduce).

REBOUND >= 5.2, < 6 (the 5.x API differs from 4.x).
"""
from __future__ import annotations

import pickle

import numpy as np
import rebound

from hybrid.stage import Stage

__all__ = ["PointMasses", "IAS15", "REBOUND_VERSION"]

REBOUND_VERSION = rebound.__version__

KINDS = ("bh", "star", "core", "companion")


class PointMasses:
    """A set of point masses integrated by REBOUND/IAS15.

    Parameters
    ----------
    masses : (n,) masses [Msun]
    positions, velocities : (n, 3) [Rsun], [Rsun / t_unit]
    kinds : n names from ``KINDS`` ("bh", "star", "core", "companion")
    softenings : (n,) softening lengths of each point mass's gravity on gas [Rsun]
                 (not used between point masses, which REBOUND treats unsoftened)
    """

    def __init__(self, masses, positions, velocities, kinds, softenings=None):
        masses = np.ascontiguousarray(masses, dtype=np.float64)
        n = masses.shape[0]
        positions = np.ascontiguousarray(positions, dtype=np.float64).reshape(n, 3)
        velocities = np.ascontiguousarray(velocities, dtype=np.float64).reshape(n, 3)
        for k in kinds:
            if k not in KINDS:
                raise ValueError(f"point-mass kind {k!r}: must be one of {KINDS}")
        self.kinds = list(kinds)
        self.softenings = (np.zeros(n) if softenings is None
                           else np.ascontiguousarray(softenings, dtype=np.float64))
        sim = rebound.Simulation()
        sim.G = 1.0
        sim.integrator = "ias15"
        sim.exact_finish_time = 1
        for i in range(n):
            sim.add(m=masses[i], x=positions[i, 0], y=positions[i, 1], z=positions[i, 2],
                    vx=velocities[i, 0], vy=velocities[i, 1], vz=velocities[i, 2])
        self._sim = sim
        self._cache = {}
        self._pending = set()

    # -- state as arrays -------------------------------------------------------------------
    @property
    def n(self) -> int:
        return self._sim.N

    @property
    def t(self) -> float:
        return self._sim.t

    @property
    def steps_done(self) -> int:
        return int(self._sim.steps_done)

    @property
    def dt_last(self) -> float:
        """Size of IAS15's last step."""
        return float(self._sim.dt_last_done)

    def index(self, kind: str) -> int:
        """Index of the first point mass of a kind (-1 if none)."""
        return self.kinds.index(kind) if kind in self.kinds else -1

    # The point masses' positions and velocities are kept here as arrays, the state the
    # Bridge reads and changes between IAS15 calls, and written to REBOUND only when REBOUND
    # needs them (before it integrates, or is read or saved whole): REBOUND's serialisation
    # costs ~13-35 us a call (ctypes), and a coupling substep reads the point masses ~10
    # times and changes them 3 times (two kicks and the drift), which made the
    # serialisation ~20% of a late substep of the thesis's method at N = 1000 (2026-12-22).
    # A lone point mass moves here alone (its straight line), REBOUND only told its time.
    _FIELDS = {"m": 1, "xyz": 3, "vxvyvz": 3}

    def _read(self, field: str) -> np.ndarray:
        """The current array of ``field`` (this object's own: not to be written by the
        caller)."""
        a = self._cache.get(field)
        if a is None:
            width = self._FIELDS[field]
            a = np.empty((self.n,) if width == 1 else (self.n, width))
            self._sim.serialize_particle_data(**{field: a})
            self._cache[field] = a
        return a

    def _write(self, field: str, a: np.ndarray) -> None:
        """``field`` is now ``a`` (owned from here on); REBOUND learns it at ``_sync``."""
        self._cache[field] = a
        self._pending.add(field)

    def _sync(self) -> None:
        """Write the fields changed here to REBOUND."""
        for field in self._pending:
            self._sim.set_serialized_particle_data(**{field: self._cache[field]})
        self._pending.clear()

    @property
    def simulation(self):
        """The REBOUND simulation, brought up to date (for reading; changes made to it
        directly are not seen by this object's arrays)."""
        self._sync()
        return self._sim

    def masses(self) -> np.ndarray:
        return self._read("m").copy()

    def positions(self) -> np.ndarray:
        return self._read("xyz").copy()

    def velocities(self) -> np.ndarray:
        return self._read("vxvyvz").copy()

    def set_velocities(self, v: np.ndarray) -> None:
        self._write("vxvyvz", np.array(v, dtype=np.float64, order="C").reshape(self.n, 3))

    def set_particle(self, k: int, mass: float, position, velocity) -> None:
        """Point mass k's new mass, position and velocity (a sink that swallowed gas,
        hybrid.bh.sink). IAS15's step history only seeds its predictor, so a change
        between steps is as safe as the Bridge's kicks."""
        self._sync()
        self._cache.clear()
        p = self._sim.particles[int(k)]
        p.m = float(mass)
        p.x, p.y, p.z = (float(c) for c in position)
        p.vx, p.vy, p.vz = (float(c) for c in velocity)

    # -- evolution ---------------------------------------------------------------------------
    def integrate(self, t: float) -> None:
        """Advance to exactly time t with IAS15 (a lone point mass: the exact straight line,
        since IAS15's convergence test has no force to measure and warns on every step)."""
        sim = self._sim
        if sim.N == 1:
            dt = t - sim.t
            self._write("xyz", self._read("xyz") + dt * self._read("vxvyvz"))
            sim.t = t
            return
        self._sync()
        self._cache.pop("xyz", None)
        self._cache.pop("vxvyvz", None)
        sim.integrate(t, exact_finish_time=1)

    def kick(self, dv: np.ndarray) -> None:
        """Add velocity increments dv, shape (n, 3), to the point masses."""
        self._write("vxvyvz", self._read("vxvyvz") + dv)

    def set_step_hint(self, dt: float) -> None:
        """Set IAS15's next trial step (above the coupling step, so one chunk = one step)."""
        self._sim.dt = float(dt)

    # -- diagnostics -------------------------------------------------------------------------
    def energy(self) -> float:
        """Kinetic plus mutual (unsoftened) potential energy of the point masses."""
        return float(self.simulation.energy())

    def kinetic_energy(self) -> float:
        v = self.velocities()
        return float(0.5 * np.sum(self.masses() * np.einsum("ij,ij->i", v, v)))

    # -- checkpoints ---------------------------------------------------------------------------
    def to_bytes(self) -> bytes:
        """The complete REBOUND state (including IAS15's internals) for an exact restart."""
        return pickle.dumps((self.simulation, self.kinds, self.softenings))

    @classmethod
    def from_bytes(cls, blob: bytes) -> "PointMasses":
        """The point masses of ``to_bytes``, to continue exactly where they were."""
        sim, kinds, soft = pickle.loads(blob)
        obj = cls.__new__(cls)
        obj._sim, obj.kinds, obj.softenings = sim, list(kinds), np.asarray(soft)
        obj._cache = {}
        obj._pending = set()
        return obj


class IAS15(Stage):
    """The point masses' integrator: REBOUND with IAS15 (the "nbody" level of a step: the
    Bridge's drift of the point masses, hybrid.bridge). ``start`` makes the PointMasses of a
    run from its initial arrays."""

    name = "nbody.ias15"
    level = "nbody"

    def __init__(self, kinds):
        self.kinds = tuple(kinds)

    def describe(self) -> str:
        return f"REBOUND IAS15 for {', '.join(self.kinds)}"

    def references(self) -> tuple[str, ...]:
        return ("Rein & Liu 2012, A&A 537, A128 (REBOUND)",
                "Rein & Spiegel 2015, MNRAS 446, 1424 (IAS15)")

    @staticmethod
    def start(pts: dict) -> PointMasses:
        """PointMasses from the arrays of hybrid.initial (masses, positions, velocities,
        kinds, softenings)."""
        return PointMasses(pts["masses"], pts["positions"], pts["velocities"], pts["kinds"],
                           pts["softenings"])

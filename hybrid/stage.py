"""The protocol every physics stage of a step follows.

A stage is one physics effect of a step (hydrodynamics, self-gravity, gas <-> point-mass
gravity, and next the BH's accretion feedback), built once from its scene section by
hybrid.pipeline.build_stages. A section that is absent builds no stage, so physics that is
off costs nothing. The driver (hybrid.driver) and the Bridge (hybrid.bridge) talk to every
stage through the methods below; a stage implements the ones it needs and inherits the
empty defaults for the rest (SWIFT's no-op scheme, REBOUND's unset hooks).

Levels (the r-RESPA split of hybrid.bridge):

* ``"slow"``: ``compute`` writes (the first slow stage) or adds to gas.acc and gas.du, once
  per step at the full force evaluation (hydro, self-gravity, the accretion feedback on the
  BH); a sink (hybrid.bh.sink) acts once per step too, through ``accrete``; the Bridge takes the part of the pair forces that involves the fast particles
  (``subset``) onto the coupling substeps;
* ``"fast"``: ``compute`` fills the stage's own derivatives after every coupling substep and
  ``kick`` applies them over a half substep (gas <-> point-mass gravity);
* ``"nbody"``: the point masses' own integrator (REBOUND IAS15, hybrid.nbody).

Arguments: ``gas`` is the hybrid.state.GasState, ``points`` the hybrid.nbody.PointMasses (or
None); all in code units (hybrid.units).
"""
from __future__ import annotations

import numpy as np

__all__ = ["Stage", "LEVELS"]

LEVELS = ("slow", "fast", "nbody")


class Stage:
    """One physics effect of a step (see the module docstring)."""

    #: dotted name, as ``hybrid info`` prints it ("sph.hydro", "gravity.tree")
    name: str = ""
    #: "slow", "fast" or "nbody"
    level: str = ""
    #: names of the per-particle arrays the stage keeps between calls (attributes, None
    #: until first computed): permuted with the gas (``reorder``) and written to checkpoints
    ARRAYS: tuple[str, ...] = ()
    #: names of the other attributes a step reads from the previous one (numbers, or small
    #: arrays that do not follow the gas): written to checkpoints, so that a resumed run
    #: continues bit for bit (``state`` / ``restore``)
    SCALARS: tuple[str, ...] = ()

    def describe(self) -> str:
        """One line: what this stage does with which settings."""
        return self.name

    def references(self) -> tuple[str, ...]:
        """The papers (with equation numbers) this stage implements."""
        return ()

    def compute(self, gas, points) -> None:
        """Its accelerations and du/dt at the current positions, velocities and u."""

    def kick(self, gas, points, dt: float) -> None:
        """Fast stages: apply the derivatives of the last ``compute`` over dt."""

    def subset(self, gas, points, split, acc, du, update: bool = True) -> None:
        """Slow stages: add to acc (N, 3) and du (N,) the part of this stage's forces that
        the Bridge's fast particles of one level take onto the substeps: the pairs with a
        particle of ``split.members`` and none of ``split.exclude`` (the faster levels', or
        None; hybrid.bridge); ``update``: bring what that part depends on up to date first
        (the density of ``split.update`` on a substep), else use the state of the last
        ``compute``."""

    def rebase(self, gas) -> None:
        """Fast stages, at a synchronised state whose slow forces were just evaluated
        (before the fast ones): take up what the fast forces of the coming step hold fixed
        (the averaged point-mass softening's h, hybrid.gravity.coupling)."""

    def closing_forces(self, gas, points):
        """Fast stages, at a step's closing full evaluation (after the slow forces): the
        part of the stage's force that the substeps did not carry, as (gas acc (N, 3),
        point-mass acc (n_pm, 3)) for the closing slow kick, or None; the stage is then
        rebased and computed at the new state (the next step's first kick)."""
        return None

    #: one line for ``hybrid info`` on the step limit of ``timesteps`` ("" for none)
    TIMESTEP_DOC: str = ""

    def timesteps(self, gas, points):
        """Each particle's step limit from this stage's physics ((N,) array), or None for
        none; the Bridge takes the smallest of every stage's limits (hybrid.bridge)."""
        return None

    def accrete(self, gas, points, run, dt: float, dt_next: float = 0.0):
        """Between two steps, at a synchronised state (dt: the length of the step that
        ended; dt_next: the length the coming step will have, as the split chose it): the
        indices of the gas particles this stage takes out of the gas (a sink
        swallowing them, having handed their mass, momentum and energy to the point masses
        and the run's ledgers), or None. The driver removes them from the gas, every stage
        and the split, and brings every force up to date (before_removal, after_removal;
        a full evaluation when a slow stage has no LOCAL_REMOVAL)."""
        return None

    #: slow stages: whether ``before_removal`` / ``after_removal`` bring the stage's part of
    #: gas.acc, gas.du up to date after a sink swallowed gas, without a full compute. The
    #: driver evaluates every force again when any slow stage cannot (the safe default).
    LOCAL_REMOVAL: bool = False

    def before_removal(self, gas, points, gone, near) -> None:
        """Slow stages, between steps, before the particles ``gone`` (int indices) leave
        the gas: take out of gas.acc and gas.du (which hold every slow stage's full forces
        of the last compute here) the stage's terms that the removal changes. ``near``
        (N,) bool: the particles left whose density sum holds a gone particle (their h, rho
        change)."""

    def after_removal(self, gas, points, near, keep) -> None:
        """After the gas was reduced to the old indices ``keep`` (in their new order):
        add the terms of the stage for the new state back; ``near``: the particles of
        before_removal in the new numbering (int indices). Called in stage order, so the
        hydro's densities are new when the later stages run."""

    def end_step(self, run, dt: float) -> None:
        """After a step of dt: book what the stage injected into or removed from the gas
        over the step in the run's ledgers (hybrid.state.RunState, e.g. e_fb_cum)."""

    def energy(self, gas, points) -> float:
        """Its potential energy at the current state [E_unit] (0 for none)."""
        return 0.0

    def columns(self, gas, points, row: dict) -> None:
        """Fill its diagnostics columns (hybrid.io.diagnostics.COLUMNS) in row."""

    def arrays(self) -> dict[str, np.ndarray]:
        """The per-particle arrays of ``ARRAYS`` that exist, by name."""
        out = {}
        for name in self.ARRAYS:
            a = getattr(self, name)
            if a is not None:
                out[name] = a
        return out

    def state(self) -> dict:
        """Everything of the stage a checkpoint holds: its ARRAYS and SCALARS, by name
        (those not yet computed left out)."""
        out = self.arrays()
        for name in self.SCALARS:
            v = getattr(self, name)
            if v is not None:
                out[name] = np.asarray(v)
        return out

    def restore(self, saved: dict) -> None:
        """Take back what ``state`` gave (read from a checkpoint): arrays as they are,
        0-d values as Python numbers."""
        for name, v in saved.items():
            if name not in self.ARRAYS and name not in self.SCALARS:
                raise ValueError(f"checkpoint: stage {self.name} keeps no '{name}'")
            v = np.asarray(v)
            setattr(self, name, v.item() if v.ndim == 0 else np.array(v))

    def reorder(self, order) -> None:
        """Permute the per-particle arrays the stage keeps (the gas was sorted by order)."""
        for name, a in self.arrays().items():
            setattr(self, name, np.ascontiguousarray(a[order]))

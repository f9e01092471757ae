"""The run loop: the only place that knows the order of a step.

A :class:`Simulation` is built from a resolved :class:`hybrid.scene.Scene`. Its stages (one
object per physics effect, hybrid.pipeline.build_stages) are built once; a stage the scene
does not name is absent and costs nothing. The step is ordered in :meth:`Simulation._step`;
what each stage computes lives in its own module, the step-size choice and the fast/slow
split in hybrid.bridge, the diagnostics row in hybrid.analysis.diagnostics.

Orbit-only scenes (``star.point_mass = true``) have a single stage, ``nbody.ias15``: the
point masses are advanced by REBOUND from output time to output time, and IAS15 chooses its
own steps. Coupled scenes use the operator-split Bridge (Fujii et al. 2007, PASJ 59, 1095):
kick (dt/2), drift (SPH step for gas, ``integrate`` for point masses), kick (dt/2), with the
gas <-> point-mass coupling on its own substeps inside the step (r-RESPA).

Outputs (run directory of DESIGN.md): ``scene.toml`` (resolved), ``diagnostics.csv`` (a row
per ``output.diagnostics_dt`` and one at the end), ``snapshots/snap_NNNN.h5`` (one at t = 0,
one per ``output.snapshot_dt``, one at the end) and ``checkpoint.h5``.
"""
from __future__ import annotations

import math
import time
from pathlib import Path
from typing import Callable, Optional

import numpy as np

from hybrid.analysis.diagnostics import diagnostics_row
from hybrid.bridge import Bridge
from hybrid.initial import build_initial
from hybrid.io.checkpoint import read_checkpoint, write_checkpoint
from hybrid.io.diagnostics import COLUMNS, DiagnosticsWriter, keep_diagnostics_until
from hybrid.io.snapshot import write_snapshot
from hybrid.nbody import PointMasses
from hybrid.pipeline import build_stages
from hybrid.provenance import record_segment
from hybrid.resources import check_memory
from hybrid.scene import Scene, SceneError, resume_scene
from hybrid.sph.density import DensityError
from hybrid.state import RunState
from hybrid.units import get_units

__all__ = ["Simulation", "run", "RunDirectoryError"]

# Two times closer than this fraction of the output interval are the same output time.
_TIME_EPS = 1e-9


class RunDirectoryError(ValueError):
    """The output directory cannot be used (it already holds a run)."""


class Simulation:
    """One run of a scene.

    Parameters
    ----------
    scene : a validated Scene
    out : run directory, or None to keep everything in memory (notebooks, tests)
    overwrite : allow ``out`` to hold an earlier run (its files are replaced)

    The diagnostics are available as arrays (``sim.diagnostics``), the point masses through
    ``sim.point_mass_state()`` and the gas as ``sim.gas`` (a GasState), all in code units
    (see :mod:`hybrid.units`); ``sim.stages`` are the run's stages (``hybrid.pipeline``).
    ``sim.add_output_callback(fn)`` calls ``fn(sim, row)`` at each diagnostics output.
    """

    def __init__(self, scene: Scene, out: str | Path | None = None, *, overwrite: bool = False):
        scene.validate()
        out = Path(out) if out is not None else None
        if out is not None:
            _check_run_directory(out, overwrite)
        # the stages first: a scene naming physics that is not available is refused before
        # the star is built (and relaxed)
        self._build(scene, out)
        check_memory(scene)   # a clear error now, not numpy's MemoryError in the set-up
        gas, pts, box, self.setup = build_initial(scene)
        self._assemble(gas, self.stages.nbody.start(pts) if pts is not None else None, box)
        self.state = RunState(gas=gas, extra={"box": [float(b) for b in self.box]})

    def _build(self, scene: Scene, out: Optional[Path]) -> None:
        """The scene's units and stages, and empty outputs."""
        self.scene = scene
        self.units = get_units(scene.units.constants)
        self.out = out
        self.stages = build_stages(scene, self.units)
        self._callbacks: list[Callable] = []
        self._rows: dict[str, list] = {c: [] for c in COLUMNS}
        self._diag_writer: Optional[DiagnosticsWriter] = None
        self._started = False
        self._resumed = False
        self._wall = None   # (perf_counter at run(), wall seconds before it), set by run()

    def _assemble(self, gas, points: Optional[PointMasses], box) -> None:
        """The periodic box, the point masses and the Bridge for this gas."""
        self.box = np.asarray(box, np.float64)
        if self.stages.hydro is not None:
            self.stages.hydro.set_box(self.box)  # a test box's period comes with its particles
        self.points = points
        self.bridge = (Bridge(self.scene.timestep, self.stages.hydro, self.stages.gravity,
                              self.stages.coupling, self.stages.limiters)
                       if gas is not None else None)

    @classmethod
    def from_checkpoint(cls, path: str | Path, overrides: list[str] | None = None, *,
                        out: str | Path | None = None) -> "Simulation":
        """Continue a run from its checkpoint (``RUN_DIR/checkpoint.h5``), exactly: the
        gas, REBOUND's state with IAS15's internals, the clock, counters and ledgers, the
        split's state and every stage's arrays and numbers are those the run had, so the
        steps that follow are bit for bit those the run would have taken (the first is the
        one after the checkpoint; nothing is recomputed). ``overrides`` may change only
        RESUME_KEYS (when to stop and what to write); any other key would change the
        physics of the run and is refused (SceneError naming it). Outputs continue in
        ``out`` (default: the checkpoint's folder): diagnostics rows and snapshots written
        after the checkpoint by the run that stopped are dropped and written again."""
        path = Path(path)
        if path.is_dir():
            path = path / "checkpoint.h5"
        if not path.is_file():
            raise RunDirectoryError(f"{path}: no checkpoint to resume from")
        run, text, blob, saved = read_checkpoint(path)
        old = resume_scene(text, [], path.parent)
        scene = resume_scene(text, overrides, path.parent) if overrides else old
        if scene.run.t_end <= run.t * (1 + 1e-15):
            raise SceneError("run.t_end", f"the run has reached t = {run.t:.6g} (run.t_end = "
                             f"{scene.run.t_end:g}): give a later run.t_end to continue it")
        sim = cls.__new__(cls)
        sim._build(scene, Path(out) if out is not None else path.parent)
        points = PointMasses.from_bytes(blob) if blob is not None else None
        sim._assemble(run.gas, points, run.extra.get("box", (0.0, 0.0, 0.0)))
        sim.setup = {"resumed_from": str(path)}
        for stage in sim.stages:
            if stage.name in saved:
                stage.restore(saved[stage.name])
        if sim.bridge is not None and "bridge" in saved:
            sim.bridge.restore(saved["bridge"])
        coupling = sim.stages.coupling
        if coupling is not None and run.gas is not None and (
                "pot" not in saved.get(coupling.name, {})):
            # a checkpoint written before 2026-12-17 holds the coupling's pull but not its
            # potential and energy, which the diagnostics read: recomputed at the same
            # positions (the pull comes out the same, bit for bit)
            coupling.compute(run.gas, points)
        sim.state = run
        sim._resumed = True
        # outputs whose interval changed are next due at the new interval's next multiple
        o, old = scene.output, old.output
        for key, attr in (("diagnostics_dt", "next_diagnostics"),
                          ("snapshot_dt", "next_snapshot"),
                          ("checkpoint_dt", "next_checkpoint")):
            if getattr(o, key) != getattr(old, key):
                setattr(run, attr, sim._after(run.t, getattr(o, key)))
        return sim

    # -- public API -----------------------------------------------------------------------------
    @property
    def t(self) -> float:
        return self.state.t

    @property
    def star_info(self) -> Optional[dict]:
        """How the star was relaxed (steps, t_relax, E_kin/|E_pot|, converged, cached)."""
        return self.setup.get("relaxation")

    @property
    def gas(self):
        return self.state.gas

    @property
    def hydro(self):
        return self.stages.hydro

    @property
    def gravity(self):
        return self.stages.gravity

    @property
    def coupling(self):
        return self.stages.coupling

    @property
    def diagnostics(self) -> dict[str, np.ndarray]:
        """All diagnostics rows so far as column arrays (code units)."""
        return {k: np.asarray(v) for k, v in self._rows.items()}

    def add_output_callback(self, fn: Callable) -> None:
        """Call ``fn(sim, row)`` after every diagnostics row."""
        self._callbacks.append(fn)

    def point_mass_state(self) -> dict:
        """Point masses as arrays: masses (n,), positions (n, 3), velocities (n, 3), kinds."""
        if self.points is None:
            return None
        return {"masses": self.points.masses(), "positions": self.points.positions(),
                "velocities": self.points.velocities(), "kinds": list(self.points.kinds),
                "softenings": self.points.softenings}

    def run(self, t_end: float | None = None) -> "Simulation":
        """Advance to t_end (default: run.t_end), writing outputs on schedule."""
        t_end = self.scene.run.t_end if t_end is None else float(t_end)
        # the wall time spent on the run, over all its resumes (checkpoints keep it)
        self._wall = (time.perf_counter(), float(self.state.extra.get("wall_s", 0.0)))
        self._start()
        try:
            while self.state.t < t_end * (1 - 1e-15) and self.state.steps < \
                    self.scene.run.max_steps:
                self._advance(min(self._next_output_time(), t_end))
                self._scheduled_outputs()
            self._final_outputs()
        finally:
            self.close()
        return self

    def step(self) -> "Simulation":
        """Advance by one step (gas: one KDK step, shortened to land on the next output
        time; orbit-only: to the next output time) and do the outputs that are due."""
        self._start()
        self._advance(min(self._next_output_time(), self.scene.run.t_end), max_steps=1)
        self._scheduled_outputs()
        return self

    def close(self) -> None:
        if self._diag_writer is not None:
            self._diag_writer.close()
            self._diag_writer = None

    # -- the step ---------------------------------------------------------------------------
    def _advance(self, t_target: float, max_steps: int | None = None) -> None:
        """Advance the state to t_target (an output time or t_end), or by max_steps."""
        st = self.state
        if st.gas is None:
            # Orbit-only: IAS15 takes its own steps up to the exact output time.
            steps0 = self.points.steps_done
            self.points.integrate(t_target)
            st.steps += self.points.steps_done - steps0
            st.dt = self.points.dt_last
            st.t = t_target
            return
        stop = self.scene.run.max_steps if max_steps is None else min(
            self.scene.run.max_steps, st.steps + max_steps)
        split = self.bridge.state
        while st.t < t_target and st.steps < stop:
            # the coming step's length as the split chose it (shortened below to land on
            # t_target): the horizon of a sink's predicted plunges
            if self._accrete(st.dt, min(split.dt_next, t_target - st.t)):
                split = self.bridge.state   # new forces without the swallowed gas
            dt, dt_sub = split.dt_next, split.dt_sub_next
            if not (math.isfinite(dt) and math.isfinite(dt_sub) and dt > 0.0):
                # every limit gave nan, or none limits the step (no sound speed, no force):
                # the state is not one the step can advance
                self._crash(f"the step is not a positive number (dt = {dt!r}, substep "
                            f"{dt_sub!r})")
            if dt_sub < self.scene.run.dt_floor:
                self._crash(f"timestep {dt_sub:.3e} fell below run.dt_floor = "
                            f"{self.scene.run.dt_floor:g}")
            # land exactly on the output time: split what is left into equal steps no
            # longer than the stable one (never stretch a step past its limit)
            n_left = math.ceil((t_target - st.t) / dt * (1 - 1e-12))
            dt = (t_target - st.t) / max(n_left, 1)
            t_new = t_target if n_left <= 1 else st.t + dt
            n_sub, strides = self.bridge.substeps(dt)
            self._step(dt, t_new, n_sub, strides)
            for stage in self.stages.forces:
                stage.end_step(st, dt)
            st.dt = dt
            st.n_sub = n_sub
            st.steps += 1
            st.t = t_new
            split = self.bridge.state

    def _step(self, dt: float, t_new: float, n_sub: int, strides=(1,)) -> None:
        """One Bridge step (Fujii et al. 2007) with the fast forces subcycled (r-RESPA,
        Tuckerman, Berne & Martyna 1992, J. Chem. Phys. 97, 1990; the split is chosen by
        hybrid.bridge at the end of the previous step):

            kick (dt/2) the gas with the slow forces (gas.acc, gas.du: hydro and
                self-gravity less the fast particles' share),
            n_sub times: kick (dt/2n) with the fast forces (the fast stages: gas <-> point
                masses; the fast particles' pairs), drift the gas and let IAS15 carry the
                point masses under their own gravity (dt/n), evaluate the fast forces again
                and kick (dt/2n) with them,
            kick (dt/2) with the new slow forces.

        With the split's levels (timestep.levels > 1, hybrid.bridge) the fast particles'
        pairs of level m are kicked at the ends of their own substeps, strides[m - 1] of the
        n_sub finest ones, and evaluated again at their ends (nested r-RESPA).

        Each level is a symmetric kick-drift-kick, so the scheme is second order; every
        force in it is a sum of equal and opposite pair forces, so momentum is conserved to
        round-off. n_sub = 1 without fast particles is the plain Bridge (the gas alone: the
        KDK leapfrog of Springel 2005 sec. 4)."""
        gas, bridge = self.state.gas, self.bridge
        self._sort()
        bridge.begin_step(gas)
        half = 0.5 * dt
        gas.vel += half * gas.acc
        gas.u += half * gas.du
        t0, h = self.state.t, dt / n_sub
        for k in range(n_sub):
            self._kick_fast(0.5 * h, k)
            gas.pos += h * gas.vel
            self.hydro.wrap(gas.pos)
            if self.points is not None:
                # a trial step above the substep: one IAS15 step per drift when the point
                # masses allow it (exact_finish_time shortens it to land on t_k)
                self.points.set_step_hint(2.0 * h)
                self.points.integrate(t_new if k == n_sub - 1 else t0 + (k + 1) * h)
            self._fast_forces()
            bridge.substep(gas, self.points, k + 1, (k + 1) * h, half, h)
            self._kick_fast(0.5 * h, k + 1)
        # the slow forces need v and u at the end of the step: predict them with the old
        # derivatives
        v_half, u_half = gas.vel.copy(), gas.u.copy()
        gas.vel += half * gas.acc
        gas.u += half * gas.du
        np.maximum(gas.u, 0.0, out=gas.u)
        self._slow_forces()
        acc_close, du_close = bridge.close(gas, self.points)
        for stage in self.stages.fast:
            # the part of a fast force the substeps held fixed (the averaged softening's
            # h): its change over the step is a slow force, kicked here both ways
            closing = stage.closing_forces(gas, self.points)
            if closing is not None:
                acc_close += closing[0]
                self.points.kick(half * closing[1])
        bridge.split(gas, self.points)  # the next step's split, at the same state
        gas.vel[:] = v_half + half * acc_close
        gas.u[:] = u_half + half * du_close
        if np.any(gas.u < 0.0):
            self._crash("negative internal energy (step too long for du/dt)")
        self._check_finite()

    def _check_finite(self) -> None:
        """Stop with a crash snapshot at the first step that leaves a NaN or inf in the
        gas's primary state or the point masses (a step continued from one spreads it to
        every neighbour, and the run's output would be garbage from there on)."""
        gas = self.state.gas
        for name in ("pos", "vel", "u", "h"):
            a = getattr(gas, name)
            # one sum per array (no temporary): a NaN or inf anywhere makes it non-finite
            if not math.isfinite(float(a.sum())):
                bad = np.flatnonzero(~np.isfinite(a.reshape(gas.n, -1)).all(axis=1))
                self._crash(f"non-finite gas.{name} for {bad.size} particle(s) (IDs "
                            f"{', '.join(str(i) for i in gas.ids[bad[:5]])}"
                            f"{', ...' if bad.size > 5 else ''})")
        if self.points is not None and not (np.isfinite(self.points.positions()).all()
                                            and np.isfinite(self.points.velocities()).all()):
            self._crash("non-finite point-mass position or velocity")

    def _accrete(self, dt: float, dt_next: float) -> bool:
        """Let the stages that take gas out (a sink, hybrid.bh.sink) do so between two
        steps, where the state is synchronised (every kick of the step that ended is done;
        ``dt`` is its length, over which the gas fell in; ``dt_next`` the coming
        step's, within which a sink with accretion.predict takes what would plunge in). The forces are then brought up
        to date for the gas that is left (``_forces_without``; a full evaluation when a
        slow stage cannot do that locally, or with timestep.levels > 1) and the split chosen anew, so the step that
        follows starts from forces that are sums of equal and opposite pairs of the gas
        that is left. Returns whether anything was swallowed.

        Why between steps: the energy a swallowed particle takes out (e_acc_cum) is then
        its energy at a synchronised state. Taken after the drift and before the closing
        slow kick (until 2026-12-18), the particle and its neighbours missed half a slow
        kick, an error of first order in the step: thesis_sink, N = 400, S at alpha_E =
        100, t = 12..15 (benchmarks/accuracy/ledger_audit.py), the steps that swallowed
        changed e_tot + e_acc_cum - e_fb_cum by +9.5e-4 / +4.9e-4 / +2.6e-4 E_unit at
        sph.courant 0.3 / 0.15 / 0.075, 5-9x what all the other steps did."""
        gone = []
        for stage in self.stages.forces:
            idx = stage.accrete(self.state.gas, self.points, self.state, dt, dt_next)
            if idx is not None and len(idx):
                gone.append(idx)
        if not gone:
            return False
        # (masks, not np.unique / setdiff1d: those sort or hash all N indices)
        mask = np.ones(self.state.gas.n, np.bool_)
        for idx in gone:
            mask[idx] = False
        gone, keep = np.flatnonzero(~mask), np.flatnonzero(mask)
        if keep.size == 0:
            self._crash("the sink swallowed all the gas")
        # (the split's levels limit each particle against its neighbours through the
        # density pass's pair lists, which only a full evaluation gives)
        if self.bridge.state is not None and self.bridge.p.levels == 1 and \
                all(s.LOCAL_REMOVAL for s in self.stages.slow):
            self._forces_without(gone, keep)
        else:
            self._take(keep)
            self._forces()
        return True

    def _forces_without(self, gone: np.ndarray, keep: np.ndarray) -> None:
        """The forces of the last evaluation brought up to date for the gas without
        ``gone``, as a new evaluation would give them, at the cost of the pairs the removal
        changes: the slow stages take out the terms of the gone particles and of those
        whose density sum held one (``near``: their h changes), the gas is reduced, the
        hydro sums those densities again and the stages add their terms back (Stage.
        before_removal, after_removal); then the fast forces and the split as after any
        evaluation. The hydro's pair forces are the full pass's to the density solver's
        tolerance (~1e-6), the self-gravity differs from a new walk by the tree's error on
        the gone particles' pull; every part stays a sum of equal and opposite pairs.

        Why: a swallow came about every other step of the thesis_sink run's late phase,
        and a full evaluation each time took 19.7% of its wall time (N = 1e4, t = 0..60,
        2026-12-18, benchmarks/sink_cost.py); the local form costs O(N) per gone particle
        plus the pairs of its ~N_ngb neighbours."""
        gas, sp = self.state.gas, self.bridge.state
        # every slow stage's full forces of the last evaluation (the split took its fast
        # part out of gas.acc, gas.du)
        gas.acc += sp.acc_fast
        gas.du += sp.du_fast
        near = self.hydro.density_neighbours(gas, gone)
        for stage in self.stages.slow:
            stage.before_removal(gas, self.points, gone, near)
        self._take(keep)
        near = np.flatnonzero(near[keep])
        for stage in self.stages.slow:
            stage.after_removal(gas, self.points, near, keep)
        self._fast_forces()
        self.bridge.split(gas, self.points)

    def _forces(self) -> None:
        """All forces at the current state, and the split of the next step."""
        self._slow_forces()
        for stage in self.stages.fast:
            stage.rebase(self.state.gas)
        self._fast_forces()
        self.bridge.split(self.state.gas, self.points)

    def _slow_forces(self) -> None:
        for stage in self.stages.slow:
            stage.compute(self.state.gas, self.points)

    def _fast_forces(self) -> None:
        for stage in self.stages.fast:
            stage.compute(self.state.gas, self.points)

    def _kick_fast(self, dt: float, k: int) -> None:
        """Kick with the fast stages over dt (half a finest substep) and with the split's
        levels whose substeps start or end at the boundary k of the finest ones."""
        for stage in self.stages.fast:
            stage.kick(self.state.gas, self.points, dt)
        self.bridge.kick_levels(self.state.gas, k, 2.0 * dt)

    def _sort(self) -> None:
        """Put the particles in tree order (neighbour walks then read memory in sequence);
        every per-particle array of the stages and the split follows."""
        self._take(self.hydro.spatial_order(self.state.gas))

    def _take(self, order: np.ndarray) -> None:
        """Keep the particles ``order`` in that order (a permutation: a sort; fewer: the
        others removed) in the gas, every stage's per-particle arrays and the split."""
        self.state.gas.reorder(order)
        for stage in self.stages:
            stage.reorder(order)
        self.bridge.reorder(order)

    def _crash(self, reason: str) -> None:
        """Stop with a crash snapshot rather than crawl or continue with bad values."""
        if self.out is not None:
            write_snapshot(self.out / "snapshots" / "crash.h5", time=self.state.t,
                           units=self.units, scene=self.scene, gas=self.state.gas,
                           point_masses=self.point_mass_state(), box_size=self.box[0])
        raise FloatingPointError(f"run stopped at t = {self.state.t:.6g}: {reason}")

    # -- outputs ----------------------------------------------------------------------------
    def _start(self) -> None:
        if self._started:
            return
        self._started = True
        # which code ran each segment of the run (checkpoints keep it; hybrid info shows it)
        record_segment(self.state.extra, self.state.t)
        if self._resumed:
            self._start_resumed()
            return
        if self.state.gas is not None:
            try:
                self._forces()
            except DensityError as exc:
                # before the first step and before anything is written: the set-up's particles
                # and neighbour number do not fit, which is bad input, not a numerical stop
                g = self.state.gas
                raise SceneError(
                    "sph.n_neighbours",
                    f"the smoothing lengths of {exc.n_pending} of {g.n} particles found no "
                    f"solution in the set-up's density pass with sph.n_neighbours = "
                    f"{self.scene.sph.n_neighbours if self.scene.sph else '?'}: give more "
                    "particles (star.n_particles, initial.resolution) or another "
                    "sph.n_neighbours" + (", or star.placement = \"equal_mass\""
                                          if self.scene.star is not None and
                                          self.scene.star.placement != "equal_mass" else "")
                ) from None
        o, st = self.scene.output, self.state
        # a checkpoint at t = 0 too: a run killed before its first interval resumes without
        # building (and relaxing) its star again
        st.next_diagnostics, st.next_snapshot, st.next_checkpoint = 0.0, 0.0, 0.0
        if self.out is not None:
            (self.out / "snapshots").mkdir(parents=True, exist_ok=True)
            # --overwrite: an earlier, longer run must not leave snapshots behind
            for old in (self.out / "snapshots").glob("snap_*.h5"):
                old.unlink()
            self.scene.write(self.out / "scene.toml")
            self._diag_writer = DiagnosticsWriter(self.out / "diagnostics.csv")
        self._scheduled_outputs()

    def _start_resumed(self) -> None:
        """Outputs of a resumed run: the diagnostics rows up to the checkpoint's time are
        kept (and read back into sim.diagnostics), later ones and later snapshots, written
        by the run after its last checkpoint, are removed; the scene is rewritten with its
        new keys."""
        if self.out is None:
            return
        st = self.state
        (self.out / "snapshots").mkdir(parents=True, exist_ok=True)
        for old in (self.out / "snapshots").glob("snap_*.h5"):
            if int(old.stem.split("_")[1]) >= st.n_snapshot:
                old.unlink()
        # the temporary files of writes a kill interrupted (hybrid.io.atomic: never renamed
        # onto their target, so no output is lost with them)
        for folder in (self.out, self.out / "snapshots"):
            for tmp in folder.glob(".*.tmp"):
                tmp.unlink()
        self.scene.write(self.out / "scene.toml")
        kept = keep_diagnostics_until(self.out / "diagnostics.csv", st.t)
        for row in kept:
            for k in COLUMNS:
                self._rows[k].append(row.get(k, 0.0))
        self._diag_writer = DiagnosticsWriter(self.out / "diagnostics.csv", append=True)

    def _next_output_time(self) -> float:
        st = self.state
        return min(st.next_diagnostics, st.next_snapshot, st.next_checkpoint)

    @staticmethod
    def _due(t: float, t_event: float, interval: float) -> bool:
        return t >= t_event - _TIME_EPS * interval

    @staticmethod
    def _after(t: float, interval: float) -> float:
        """The first multiple of interval strictly after t (multiples avoid drift)."""
        k = np.floor(t / interval + _TIME_EPS) + 1.0
        return float(k * interval)

    def _scheduled_outputs(self) -> None:
        st, o = self.state, self.scene.output
        if self._due(st.t, st.next_diagnostics, o.diagnostics_dt):
            self._write_diagnostics()
            st.next_diagnostics = self._after(st.t, o.diagnostics_dt)
        if self._due(st.t, st.next_snapshot, o.snapshot_dt):
            self._write_snapshot()
            st.next_snapshot = self._after(st.t, o.snapshot_dt)
        if self._due(st.t, st.next_checkpoint, o.checkpoint_dt):
            # the next time first: the checkpoint holds the state after this time's outputs
            st.next_checkpoint = self._after(st.t, o.checkpoint_dt)
            self._write_checkpoint()

    def _final_outputs(self) -> None:
        st = self.state
        if not self._rows["t"] or self._rows["t"][-1] != st.t:
            self._write_diagnostics()
        if st.extra.get("last_snapshot_t") != st.t:
            self._write_snapshot()
        self._write_checkpoint()

    def measure(self) -> dict:
        """The diagnostics row for the current state (code units;
        hybrid.analysis.diagnostics)."""
        return diagnostics_row(self.state, self.points, self.stages.forces,
                               coupling=self.stages.coupling,
                               split=self.bridge.state if self.bridge is not None else None)

    def _write_diagnostics(self) -> None:
        row = self.measure()
        for k, v in row.items():
            self._rows[k].append(v)
        if self._diag_writer is not None:
            self._diag_writer.write(row)
        for fn in self._callbacks:
            fn(self, row)

    def _write_snapshot(self) -> None:
        st = self.state
        if self.out is not None:
            path = self.out / "snapshots" / f"snap_{st.n_snapshot:04d}.h5"
            acc = self.stages.accretion
            write_snapshot(path, time=st.t, units=self.units, scene=self.scene, gas=st.gas,
                           point_masses=self.point_mass_state(),
                           accretion_rate=acc.mdot_bh if acc is not None else 0.0,
                           box_size=float(self.box[0]))
        st.n_snapshot += 1
        st.extra["last_snapshot_t"] = st.t

    def _write_checkpoint(self) -> None:
        if self._wall is not None:
            t0, before = self._wall
            self.state.extra["wall_s"] = before + time.perf_counter() - t0
        if self.out is not None:
            blob = self.points.to_bytes() if self.points is not None else None
            arrays = {s.name: st for s in self.stages if (st := s.state())}
            if self.bridge is not None and self.bridge.state is not None:
                arrays["bridge"] = self.bridge.saved()
            write_checkpoint(self.out / "checkpoint.h5", self.state, self.scene, blob, arrays)


def _check_run_directory(out: Path, overwrite: bool) -> None:
    if out.exists() and not out.is_dir():
        raise RunDirectoryError(f"--out {out}: exists and is not a directory")
    if (out / "scene.toml").exists() and not overwrite:
        raise RunDirectoryError(f"--out {out}: already holds a run (scene.toml); choose "
                                "another directory or pass --overwrite")


def run(scene: Scene | str | Path, out: str | Path | None = None, *,
        overrides: list[str] | None = None, overwrite: bool = False) -> Simulation:
    """Build and run a scene (a Scene or a TOML path) to its run.t_end; return the Simulation."""
    if not isinstance(scene, Scene):
        scene = Scene.from_toml(scene, overrides)
    elif overrides:
        scene = scene.with_overrides(overrides)
    return Simulation(scene, out, overwrite=overwrite).run()

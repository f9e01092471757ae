"""The run loop: the only place that knows the order of a step.

A :class:`Simulation` is built from a resolved :class:`hybrid.scene.Scene`. The scene's stage
list (``Scene.stages()``) is read once and fills the driver's slots; a slot whose stage is
absent is ``None`` and costs nothing.

Orbit-only scenes (``star.point_mass = true``) have a single stage, ``nbody.ias15``: the
point masses are advanced by REBOUND from output time to output time, and IAS15 chooses its
own steps. Coupled scenes use the operator-split Bridge (Fujii et al. 2007, PASJ 59, 1095):
kick (dt/2), drift (SPH step for gas, ``integrate`` for point masses), kick (dt/2), with the
gas <-> point-mass coupling on its own substeps inside the step (r-RESPA; ``_kdk``).

Outputs (run directory of DESIGN.md): ``scene.toml`` (resolved), ``diagnostics.csv`` (a row
per ``output.diagnostics_dt`` and one at the end), ``snapshots/snap_NNNN.h5`` (one at t = 0,
one per ``output.snapshot_dt``, one at the end) and ``checkpoint.h5``.
"""
from __future__ import annotations

import math
from pathlib import Path
from typing import Callable, Optional

import numpy as np

from hybrid.initial import build_initial
from hybrid.io.checkpoint import write_checkpoint
from hybrid.io.diagnostics import COLUMNS, DiagnosticsWriter
from hybrid.io.snapshot import write_snapshot
from hybrid.nbody import PointMasses
from hybrid.scene import Scene, SceneError
from hybrid.state import RunState
from hybrid.units import get_units

__all__ = ["Simulation", "run", "RunDirectoryError"]

# Two times closer than this fraction of the output interval are the same output time.
_TIME_EPS = 1e-9
# One fast particle's substep (its pair sums, both sides, its density and its near-field
# self-gravity) costs about this many particle updates of a full force pass: measured 33 vs
# 40 us per particle (thesis scene, N = 1e4, t = 60 state, 2 threads, parallel pair sums; 35
# vs 20 us at t = 10 with the serial sums of the first version). Used to choose how many
# particles are fast (_split).
_FAST_COST = 0.8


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
    (see :mod:`hybrid.units`). ``sim.add_output_callback(fn)`` calls ``fn(sim, row)`` at each
    diagnostics output.
    """

    def __init__(self, scene: Scene, out: str | Path | None = None, *, overwrite: bool = False):
        scene.validate()
        self.scene = scene
        self.units = get_units(scene.units.constants)
        self.stages = scene.stages()
        slots = {s.slot for s in self.stages}
        if "bh" in slots:
            # named physics must run or be refused, never be skipped in silence
            raise SceneError("accretion.model", f"got {scene.accretion.model!r}: accretion "
                             "feedback is not available in this version yet; set "
                             "accretion.model = 'none'")
        self.out = Path(out) if out is not None else None
        if self.out is not None:
            _check_run_directory(self.out, overwrite)
        gas, pts, box, self.setup = build_initial(scene)
        self.box = box
        # Slots filled once from the stage list; an absent stage is None and costs nothing.
        self.hydro = None
        if "hydro" in slots:
            from hybrid.sph.hydro import Hydro

            self.hydro = Hydro(scene.sph, scene.eos, self.units, box,
                               self_gravity="self_gravity" in slots)
        self.gravity = None
        if "self_gravity" in slots:
            from hybrid.gravity.stage import SelfGravity

            self.gravity = SelfGravity(scene.gravity, self.hydro.kid)
        self.points: Optional[PointMasses] = None
        if pts is not None:
            self.points = PointMasses(pts["masses"], pts["positions"], pts["velocities"],
                                      pts["kinds"], pts["softenings"])
        self.coupling = None
        if "coupling" in slots:
            from hybrid.gravity.stage import PointMassCoupling

            self.coupling = PointMassCoupling(self.hydro.kid)
        self.state = RunState(gas=gas)
        self._callbacks: list[Callable] = []
        self._rows: dict[str, list] = {c: [] for c in COLUMNS}
        self._diag_writer: Optional[DiagnosticsWriter] = None
        self._started = False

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
        if self.state.gas is not None:
            st = self.state
            stop = self.scene.run.max_steps if max_steps is None else min(
                self.scene.run.max_steps, st.steps + max_steps)
            while st.t < t_target and st.steps < stop:
                dt, dt_sub = st.dt_next, st.dt_sub_next
                if dt_sub < self.scene.run.dt_floor:
                    self._crash(f"timestep {dt_sub:.3e} fell below run.dt_floor = "
                                f"{self.scene.run.dt_floor:g}")
                # land exactly on the output time: split what is left into equal steps no
                # longer than the stable one (never stretch a step past its limit)
                n_left = math.ceil((t_target - st.t) / dt * (1 - 1e-12))
                dt = (t_target - st.t) / max(n_left, 1)
                t_new = t_target if n_left <= 1 else st.t + dt
                n_sub = max(1, math.ceil(dt / dt_sub * (1 - 1e-12)))
                self._kdk(dt, t_new, n_sub)
                st.dt = dt
                st.n_sub = n_sub
                st.steps += 1
                st.t = t_new
            return
        if self.state.gas is None:
            # Orbit-only: IAS15 takes its own steps up to the exact output time.
            steps0 = self.points.steps_done
            self.points.integrate(t_target)
            self.state.steps += self.points.steps_done - steps0
            self.state.dt = self.points.dt_last
            self.state.t = t_target

    def _split(self) -> None:
        """Choose the next step, its substep and the fast particles, and split the forces.

        Called right after a full force evaluation (gas.acc, gas.du hold all the hydro and
        self-gravity). Each particle's limit d_i is the smallest of its SPH limits (Courant,
        force with the point masses' pull included, du/dt; hydro.particle_timesteps) and,
        with point masses, its proximity limits (r / v, sqrt(r / a) to each; StarSmasher's
        dt5, dt6) x sph.courant x bh.proximity_factor. With bh.subcycle the particles with
        the k shortest limits are 'fast': the step is the (k+1)-th shortest limit and the
        fast particles' hydro pairs (both sides) and the near field of their self-gravity
        (within gas.r_switch, hybrid.gravity.near) move from gas.acc, gas.du into
        gas.acc_fast, gas.du_fast and take substeps d_sub with the coupling: the shortest
        limit, with the proximity limits x bh.substep_factor. k (at most
        bh.subcycle_fraction N) minimises the estimated work per unit time,
        N / d_(k) + _FAST_COST k / d_sub, against N / d_sub for k = 0 (one global step of
        d_sub: the gas deep in a well keeps the substeps' limit), among the k whose step is
        at least twice d_sub. Without bh.subcycle or point masses the step is the shortest
        limit and nothing is fast, and a star far from any point mass (no proximity limit
        among the shortest) runs exactly as with one global step."""
        gas, st = self.state.gas, self.state
        d = (self.hydro.particle_timesteps(gas) if self.coupling is None else
             self.hydro.particle_timesteps(gas, gas.acc + gas.acc_pm))
        d_sub = float(d.min())
        if self.coupling is not None:
            pts = self.points
            prox = self.coupling.timesteps(gas, pts.positions(), pts.velocities(),
                                           pts.masses(), pts.softenings)
            # gas orbiting inside the softening of a point mass has omega dt = C f: KDK's
            # energy error there scales as (C f)^2 and the well is deep, so f < 1
            prox *= self.hydro.p.courant * self.scene.proximity_factor
            d_sub = min(d_sub, self.scene.substep_factor * float(prox.min()))
            np.minimum(d, prox, out=d)
        k_max = int(self.scene.subcycle_fraction * gas.n) if (
            self.coupling is not None and self.scene.subcycle) else 0
        d_glob = float(d.min())   # one global step
        k = 0
        if k_max > 0:
            # with the split on, a global step too gives the gas deep in a well the
            # substeps' limit (bh.substep_factor): with d.min() that gas stepped 4x longer
            # whenever no split paid, and the energy drifted (bh.softening = 0.5, t = 30-40,
            # docs/scenes.md)
            d_glob = d_sub
            # the k_max + 1 shortest limits, sorted; leaving out the k shortest makes the
            # step part[k] and costs k fast particles' pair sums on substeps of d_sub
            part = np.sort(np.partition(d, k_max)[:k_max + 1])
            ks = np.arange(k_max + 1)
            rate = gas.n / part + _FAST_COST * ks / d_sub   # work per unit time
            rate[part < 2.0 * d_glob] = np.inf   # not worth it below a doubled step
            rate[0] = gas.n / d_glob
            k = int(np.argmin(rate))
        if k == 0:
            st.dt_next = st.dt_sub_next = d_glob
            gas.fast[:] = False
        else:
            st.dt_next, st.dt_sub_next = float(part[k]), d_sub
            gas.fast[:] = d < part[k]
        gas.acc_fast[:] = 0.0
        gas.du_fast[:] = 0.0
        gas.r_switch[:] = 0.0
        if gas.fast.any():
            members = np.flatnonzero(gas.fast)
            if self.gravity is not None:
                # the members' self-gravity from within R_i = 2 h_i + |v_i - v_pm| dt of
                # them (switched off by 2 R_i) takes the substeps: a source farther than
                # the member's own path over the step (relative to the point mass it
                # orbits) plus its softening pulls with a force that changes slowly on it
                pm_x, pm_v = self.points.positions(), self.points.velocities()
                d2 = ((gas.pos[members, None, :] - pm_x[None, :, :]) ** 2).sum(axis=2)
                v_rel = gas.vel[members] - pm_v[np.argmin(d2, axis=1)]
                gas.r_switch[members] = (2.0 * gas.h[members] + st.dt_next
                                         * np.sqrt((v_rel * v_rel).sum(axis=1)))
            self.hydro.subset(gas, members, gas.acc_fast, gas.du_fast, update=False)
            self._near_gravity(members, gas.acc_fast)
            gas.acc -= gas.acc_fast
            gas.du -= gas.du_fast

    def _near_gravity(self, members, acc) -> None:
        """Add the fast part of the members' self-gravity (their switched near-field pairs,
        hybrid.gravity.near) to acc, on the tree of the current positions."""
        if self.gravity is not None and members.size:
            self.gravity.subset(self.state.gas, members, self.hydro.tree, acc)

    def _forces(self) -> None:
        """All accelerations and heating rates at the current positions, split."""
        self._slow_forces()
        self._fast_forces()
        self._split()

    def _slow_forces(self) -> None:
        """Hydro and self-gravity (all pairs): gas.acc, gas.du (and rho, h, P, ...)."""
        gas = self.state.gas
        self.hydro.compute(gas)
        if self.gravity is not None:
            # the SPH pass's pair lists carry the softening (one neighbour search for both)
            self.gravity.compute(gas, self.hydro.tree, self.hydro.pair_lists())

    def _fast_forces(self) -> None:
        """Gas <-> point-mass gravity: gas.acc_pm and the gas's pull on the point masses."""
        if self.coupling is not None:
            pts = self.points
            self.coupling.compute(self.state.gas, pts.positions(), pts.masses(),
                                  pts.softenings)

    def _kick_fast(self, half: float, members) -> None:
        """Kick the gas with the point masses' pull and the fast pairs' forces, and hand the
        gas's pull on the point masses to REBOUND as a velocity kick."""
        if self.coupling is not None:
            gas = self.state.gas
            gas.vel += half * gas.acc_pm
            if members.size:
                gas.vel += half * gas.acc_fast
                gas.u += half * gas.du_fast
            self.points.kick(half * self.coupling.pm_acc)

    def _kdk(self, dt: float, t_new: float, n_sub: int = 1) -> None:
        """One Bridge step (Fujii et al. 2007) with the coupling and the fast particles'
        hydro pairs subcycled (r-RESPA, Tuckerman, Berne & Martyna 1992, J. Chem. Phys. 97,
        1990; the split is made in _split):

            kick (dt/2) the gas with the slow forces (hydro pairs with no fast particle,
                self-gravity),
            n_sub times: kick (dt/2n) with the fast forces (gas <-> point masses, the fast
                particles' hydro pairs), drift the gas and let IAS15 carry the point masses
                under their own gravity (dt/n), bring the fast particles' density up to date
                and kick (dt/2n) with the new fast forces,
            kick (dt/2) with the new slow forces.

        Each level is a symmetric kick-drift-kick, so the scheme is second order; every
        force in it is a sum of equal and opposite pair forces, so momentum is conserved to
        round-off. Gas orbiting deep in a point mass's softening needs steps far shorter
        than the rest: only the coupling and that gas's pairs pay for them. n_sub = 1 is
        the plain Bridge (the gas alone: the KDK leapfrog of Springel 2005 sec. 4)."""
        gas = self.state.gas
        self.hydro.sort_particles(gas)
        members = np.flatnonzero(gas.fast)
        if members.size:
            # the members' hydro neighbours (the other side of their pairs, du_fast != 0):
            # their density is not summed on the substeps but drifted from its value now
            # (Hydro.predict_density); their Balsara factors stay those of the full pass
            nbrs = np.flatnonzero((gas.du_fast != 0.0) & ~gas.fast)
            rho0, h0 = gas.rho[nbrs], gas.h[nbrs]
        half = 0.5 * dt
        gas.vel += half * gas.acc
        gas.u += half * gas.du
        t0, h = self.state.t, dt / n_sub
        for k in range(n_sub):
            self._kick_fast(0.5 * h, members)
            gas.pos += h * gas.vel
            self.hydro.wrap(gas.pos)
            if self.points is not None:
                t_k = t_new if k == n_sub - 1 else t0 + (k + 1) * h
                # a trial step above the substep: one IAS15 step per drift when the point
                # masses allow it (exact_finish_time shortens it to land on t_k)
                self.points.set_step_hint(2.0 * h)
                self.points.integrate(t_k)
            self._fast_forces()
            if members.size:
                # The fast pairs need v and u at the end of the substep. The slow kicks are
                # impulses at the ends of the step, so the state carries half of the slow
                # change in advance: predict with the slow derivatives spread over the step
                # (at t0 + dt this is the state the closing slow forces see); without this
                # the fast pairs see relative velocities off by ~dt/2 times the slow force,
                # which is large wherever the split cuts a balanced pressure gradient.
                v_k, u_k = gas.vel.copy(), gas.u.copy()
                lag = (k + 1) * h - half
                gas.vel += 0.5 * h * (gas.acc_pm + gas.acc_fast) + lag * gas.acc
                gas.u += 0.5 * h * gas.du_fast + lag * gas.du
                np.maximum(gas.u, 0.0, out=gas.u)
                self.hydro.predict_density(gas, nbrs, rho0, h0, (k + 1) * h)
                self.hydro.subset(gas, members, gas.acc_fast, gas.du_fast)
                self._near_gravity(members, gas.acc_fast)
                gas.vel[:], gas.u[:] = v_k, u_k
            self._kick_fast(0.5 * h, members)
        # the slow forces need v and u at the end of the step: predict them with the old
        # derivatives
        v_half, u_half = gas.vel.copy(), gas.u.copy()
        gas.vel += half * gas.acc
        gas.u += half * gas.du
        np.maximum(gas.u, 0.0, out=gas.u)
        self._slow_forces()
        acc_close, du_close = gas.acc, gas.du
        if members.size:
            # the slow part of this step's split, at the same state
            fast_acc, fast_du = np.empty_like(gas.acc), np.empty_like(gas.du)
            self.hydro.subset(gas, members, fast_acc, fast_du, update=False)
            self._near_gravity(members, fast_acc)
            acc_close, du_close = gas.acc - fast_acc, gas.du - fast_du
        else:
            acc_close, du_close = gas.acc.copy(), gas.du.copy()
        self._split()  # the next step's split, at the same state
        gas.vel[:] = v_half + half * acc_close
        gas.u[:] = u_half + half * du_close
        if np.any(gas.u < 0.0):
            self._crash("negative internal energy (step too long for du/dt)")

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
        if self.state.gas is not None:
            self._forces()
        o, st = self.scene.output, self.state
        st.next_diagnostics, st.next_snapshot, st.next_checkpoint = 0.0, 0.0, o.checkpoint_dt
        if self.out is not None:
            (self.out / "snapshots").mkdir(parents=True, exist_ok=True)
            # --overwrite: an earlier, longer run must not leave snapshots behind
            for old in (self.out / "snapshots").glob("snap_*.h5"):
                old.unlink()
            self.scene.write(self.out / "scene.toml")
            self._diag_writer = DiagnosticsWriter(self.out / "diagnostics.csv")
        self._scheduled_outputs()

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
            self._write_checkpoint()
            st.next_checkpoint = self._after(st.t, o.checkpoint_dt)

    def _final_outputs(self) -> None:
        st = self.state
        if not self._rows["t"] or self._rows["t"][-1] != st.t:
            self._write_diagnostics()
        if st.extra.get("last_snapshot_t") != st.t:
            self._write_snapshot()
        self._write_checkpoint()

    def measure(self) -> dict:
        """The diagnostics row for the current state (code units)."""
        st = self.state
        row = {c: 0.0 for c in COLUMNS}
        row.update(t=st.t, dt=st.dt, n_sub=st.n_sub, steps=st.steps, e_fb_cum=st.e_fb_cum)
        p = np.zeros(3)
        lz = 0.0
        e_kin = e_pot = 0.0
        if self.points is not None:
            m, x, v = self.points.masses(), self.points.positions(), self.points.velocities()
            e_kin_pm = self.points.kinetic_energy()
            e_kin += e_kin_pm
            e_pot += self.points.energy() - e_kin_pm
            p += (m[:, None] * v).sum(axis=0)
            lz += float(np.sum(m * (x[:, 0] * v[:, 1] - x[:, 1] * v[:, 0])))
            ibh = self.points.index("bh")
            if ibh >= 0:
                row["bh_mass"] = m[ibh]
                row.update(bh_x=x[ibh, 0], bh_y=x[ibh, 1], bh_z=x[ibh, 2])
                istar = self.points.index("star")
                if istar >= 0:
                    row["sep_core"] = float(np.linalg.norm(x[istar] - x[ibh]))
                    row.update(rem_x=x[istar, 0], rem_y=x[istar, 1], rem_z=x[istar, 2])
                elif self.state.gas is not None:
                    ic = self.points.index("core")
                    core = None if ic < 0 else (m[ic], x[ic], v[ic])
                    self._measure_remnant(row, m[ibh], x[ibh], v[ibh], core)
        if self.state.gas is not None:
            gas = self.state.gas
            ek, ei = self.hydro.energies(gas)
            e_kin += ek
            row["e_int"] = ei
            row["n_fast"] = int(np.count_nonzero(gas.fast))
            if self.gravity is not None:
                # the tree and pair lists of the last full pass, at these positions
                e_pot += self.gravity.energy(gas, self.hydro.tree, self.hydro.pair_lists())
            if self.coupling is not None:
                e_pot += self.coupling.energy
            p += (gas.mass[:, None] * gas.vel).sum(axis=0)
            lz += float(np.sum(gas.mass * (gas.pos[:, 0] * gas.vel[:, 1]
                                           - gas.pos[:, 1] * gas.vel[:, 0])))
        row.update(e_kin=e_kin, e_pot=e_pot, e_tot=e_kin + e_pot + row["e_int"], px=p[0], py=p[1], pz=p[2],
                   lz=lz)
        return row

    def _measure_remnant(self, row: dict, m_bh: float, x_bh, v_bh, core=None) -> None:
        """sep_core (BH to the point-mass core, or else to the remnant's densest gas particle;
        hybrid.analysis.bound.remnant_centre), the
        bound masses (Kremer et al. 2022 sec. 2.2; hybrid.analysis.bound) and the remnant's
        centre of mass."""
        from hybrid.analysis.bound import classify_bound, remnant_centre

        gas = self.state.gas
        if core is not None:
            centre = core[1]
        else:
            pot_pm = self.coupling.pot if self.coupling is not None else np.zeros(gas.n)
            centre = gas.pos[remnant_centre(gas.rho, gas.pot, pot_pm)]
        row["sep_core"] = float(np.linalg.norm(centre - x_bh))
        b = classify_bound(gas.pos, gas.vel, gas.mass, x_bh, v_bh, m_bh, core=core)
        row.update(m_bound_bh=b.m_bound_bh, m_bound_star=b.m_bound_star,
                   m_unbound=b.m_unbound, rem_x=b.remnant_pos[0], rem_y=b.remnant_pos[1],
                   rem_z=b.remnant_pos[2])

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
            write_snapshot(path, time=st.t, units=self.units, scene=self.scene, gas=st.gas,
                           point_masses=self.point_mass_state(),
                           box_size=float(self.box[0]))
        st.n_snapshot += 1
        st.extra["last_snapshot_t"] = st.t

    def _write_checkpoint(self) -> None:
        if self.out is not None:
            blob = self.points.to_bytes() if self.points is not None else None
            write_checkpoint(self.out / "checkpoint.h5", self.state, self.scene, blob)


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


def relax(scene: Scene, gas, adiabat, *, log=None):
    """Relax an SPH star in isolation (a star's set-up; Lucy 1977 style damping): KDK steps
    of hydro + self-gravity with each particle held on its adiabat (``adiabat.hold``) and the
    velocities damped, v <- v exp(-dt / tau), tau = star.relax_damping_tdyn t_dyn, until
    E_kin / |E_pot| < star.relax_tolerance or star.relax_time_tdyn dynamical times have
    passed. The star is re-centred at rest at the end. A point-mass core (star.core_mass)
    is held at the origin and pulls on the gas throughout. Returns (gas, info)."""
    import time as _time

    from hybrid.gravity.stage import SelfGravity
    from hybrid.scene import GravityParams
    from hybrid.sph.hydro import Hydro

    st = scene.star
    units = get_units(scene.units.constants)
    hydro = Hydro(scene.sph, scene.eos, units, self_gravity=True)
    gravity = SelfGravity(scene.gravity or GravityParams(), hydro.kid)
    t_dyn = math.sqrt(st.radius**3 / st.mass)
    tau = st.relax_damping_tdyn * t_dyn
    t_max = st.relax_time_tdyn * t_dyn
    wall0 = _time.perf_counter()

    from hybrid.gravity.point_mass import point_mass_forces

    core = None
    if st.core_mass > 0:
        # the softened core sits at the origin (the star's centre) throughout the relaxation
        core = (np.zeros((1, 3)), np.array([st.core_mass]), np.array([st.core_softening]))
    e_core = [0.0]

    def forces():
        hydro.compute(gas, hold_u=adiabat.hold)
        gravity.compute(gas, hydro.tree, hydro.pair_lists())
        if core is not None:
            e_core[0] = point_mass_forces(gas.pos, gas.mass, *core, hydro.kid, gas.acc)[2]

    forces()
    t, steps, ratio = 0.0, 0, math.inf
    c_ratio = st.relax_courant / hydro.p.courant
    while t < t_max:
        dt = c_ratio * hydro.timestep(gas)
        if dt < scene.run.dt_floor:
            raise FloatingPointError(f"relaxation: timestep {dt:.3e} below run.dt_floor")
        hydro.sort_particles(gas)
        adiabat.s = adiabat.s[hydro.last_order]
        gas.vel += 0.5 * dt * gas.acc
        gas.pos += dt * gas.vel
        forces()
        gas.vel += 0.5 * dt * gas.acc
        t += dt
        steps += 1
        e_kin, _ = hydro.energies(gas)
        ratio = e_kin / abs(gravity.energy(gas) + e_core[0])
        gas.vel *= math.exp(-dt / tau)
        if log is not None and steps % 200 == 0:
            log(f"relax: t = {t:.3f} ({t / t_dyn:.2f} t_dyn), {steps} steps, "
                f"E_kin/|E_pot| = {ratio:.2e}")
        if ratio < st.relax_tolerance:
            break
    com = np.sum(gas.mass[:, None] * gas.pos, axis=0) / gas.mass.sum()
    gas.pos -= com
    gas.vel[:] = 0.0
    info = {"t_relax": t, "t_relax_tdyn": t / t_dyn, "steps": steps, "ekin_over_epot": ratio,
            "converged": bool(ratio < st.relax_tolerance),
            "wall_s": _time.perf_counter() - wall0}
    if log is not None:
        log(f"relax: done after {steps} steps, {t / t_dyn:.2f} t_dyn, E_kin/|E_pot| = "
            f"{ratio:.2e}, {info['wall_s']:.1f} s")
    return gas, info

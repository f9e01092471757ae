"""The hydro stage: density, EOS, forces and the SPH timestep limits.

Built once per run from the scene's [sph] and [eos] sections (hybrid.pipeline; constants
coerced to plain floats and ints here, at the Python edge, so the kernels compile once).
The density pass builds the k-d tree (hybrid.tree) and its gather lists hold every pair
inside a kernel; the force pass and the self-gravity's softening (hybrid.gravity) reuse both
at the same state, so one neighbour search serves SPH and gravity.
"""
from __future__ import annotations

import math
from types import SimpleNamespace

import numpy as np

from hybrid.kernels import KERNEL_IDS
from hybrid.scene import EOSParams, SPHParams
from hybrid.sph.density import compute_density, h_log_slope, point_mass_zeta
from hybrid.sph.eos import ideal_eos, ideal_radiation_eos
from hybrid.sph.forces import (VISCOSITY_IDS, hydro_forces, hydro_subset_forces,
                               list_work_arrays)
from hybrid.sph.timestep import starsmasher_sph_timesteps
from hybrid.stage import Stage
from hybrid.tree.kdtree import build_tree, refit_tree

__all__ = ["Hydro"]

# The density pass hands its gather lists to the force pass (no second neighbour search,
# each pair summed once) while the lists fit in this many bytes; beyond it the force pass
# walks the tree itself. N = 1e6 with 128 neighbours needs ~0.8 GiB.
LIST_BYTES_MAX = 2 << 30


class Hydro(Stage):
    """SPH hydrodynamics for one scene: ``compute(gas)`` fills rho, h, P, c_s, acc, du.

    The first slow stage: its compute overwrites gas.acc and gas.du (the self-gravity adds
    to them). ``spatial_order`` gives the tree order the driver sorts the gas into between
    steps; ``particle_timesteps`` the SPH limits the Bridge chooses the step from."""

    name = "sph.hydro"
    level = "slow"
    # the pair lists' row length: a run whose rows grew takes the list path where a fresh
    # one would walk the tree once (another summation order), so a resume needs it
    SCALARS = ("_row_len",)
    # each particle's largest pair signal speed of the last force pass (the Courant
    # limit's): kept with the gas, so a step after a sink's local update (before_removal)
    # and a resumed run choose the step from it as the run did
    ARRAYS = ("vsig",)

    def __init__(self, sph: SPHParams | None, eos: EOSParams | None, units, box=None,
                 self_gravity: bool = False, point_mass_zeta: bool = False):
        self.p = sph or SPHParams()
        self.eos = eos or EOSParams()
        self.kid = KERNEL_IDS[self.p.kernel]
        self.visc = VISCOSITY_IDS[self.p.viscosity]
        self.box = np.zeros(3) if box is None else np.asarray(box, np.float64)
        self.k_over_mh = units.temperature_factor()
        self.a_rad = units.a_rad_code()
        self.temperature = None
        self.vsig = None
        self.tree = None
        self.last_order = None  # the permutation of the last reorder
        # (order, tree of the particles in that order) built ahead of a reduction by
        # tree_without: reorder(order) adopts it instead of dropping the tree
        self._next_tree = None
        # with self-gravity the density pass also gives zeta and the force loop adds the
        # softening grad-h terms (energy conservation with adaptive softening)
        self.self_gravity = bool(self_gravity)
        # gas <-> point-mass gravity averaged over both softenings (gravity.
        # point_mass_softening = "average") depends on h too: its grad-h term joins zeta
        self.point_mass_zeta = bool(point_mass_zeta)
        self._use_zeta = self.self_gravity or self.point_mass_zeta
        # neighbour-list storage, reused between steps: rows (N, K) int32, count (N,) int32,
        # and the force pass's partial sums; K starts at 1.5 N_ngb + 16 and grows when a
        # pass finds a longer row (that pass then falls back to the tree walk)
        self._rows = self._count = self._work = None
        self._row_len = int(1.5 * self.p.n_neighbours) + 16
        self._lists_valid = False  # whether _rows/_count hold the current state's pairs

    def set_box(self, box) -> None:
        """The periodic box (3,), 0 along open axes (the initial conditions give it)."""
        self.box = np.zeros(3) if box is None else np.asarray(box, np.float64)

    def list_arrays(self, n):
        """The (rows, count) storage of the density pass's pair lists for n particles
        (reused between calls; also sizes the force pass's partial sums, ``_work``), or
        None when it would exceed LIST_BYTES_MAX."""
        if n * self._row_len * 4 > LIST_BYTES_MAX:
            return None
        if self._rows is None or self._rows.shape != (n, self._row_len):
            self._rows = np.empty((n, self._row_len), np.int32)
            self._count = np.empty(n, np.int32)
        if self._work is None or self._work[1].shape[1] != n:
            self._work = list_work_arrays(n)
        return self._rows, self._count

    @property
    def list_work(self):
        """The force pass's partial-sum arrays that go with list_arrays."""
        return self._work

    def pair_lists(self):
        """(rows, count) of the last ``compute`` (each particle's neighbours j != i with
        r_ij < 2 h_i: every pair closer than 2 max(h_i, h_j) is in one row or both), or None
        when there are none or the state has changed since (reordered, moved, h updated)."""
        return (self._rows, self._count) if self._lists_valid else None

    def wrap(self, pos: np.ndarray) -> None:
        """Map positions into the periodic box [-L/2, L/2) along periodic axes."""
        for d in range(3):
            L = self.box[d]
            if L > 0:
                pos[:, d] -= L * np.floor(pos[:, d] / L + 0.5)

    def describe(self) -> str:
        p, eos = self.p, self.eos
        law = (f"h-rho summation with {p.n_neighbours} neighbours" if p.h_law == "neighbours"
               else f"limited h (thesis eq. 3.1: {p.n_neighbours} neighbours between hfloor "
                    f"{p.hfloor:g} and hceiling {p.hceiling:g} Rsun)")
        return (f"{law}, grad-h; EOS {eos.kind}; "
                f"{p.kernel} kernel, viscosity {p.viscosity} alpha={p.av_alpha:g} "
                f"beta={p.av_beta:g}" + (" with the Balsara switch" if p.balsara else ""))

    def references(self) -> tuple[str, ...]:
        refs = ["Springel & Hernquist 2002, MNRAS 333, 649 (grad-h, eqs. 5-9)",
                "Price 2012, J. Comput. Phys. 231, 759 (eqs. 35, 38)",
                "Monaghan 1992, ARA&A 30, 543 (viscosity, eq. 4.2)"
                if self.p.viscosity == "standard" else
                "Monaghan 1997, J. Comput. Phys. 136, 298 (signal-velocity viscosity)"]
        if self.p.balsara:
            refs.append("Balsara 1995, J. Comput. Phys. 121, 357")
        if self.p.kernel == "wendland_c4":
            refs.append("Dehnen & Aly 2012, MNRAS 425, 1068 (Wendland C4)")
        if self.eos.kind == "ideal+radiation":
            refs.append("Seitanakis 2019, eq. 1.9 (ideal gas + radiation)")
        return tuple(refs)

    def spatial_order(self, gas) -> np.ndarray:
        """The tree (spatial) order to sort the particles into between steps, so that
        neighbour walks read memory in sequence.

        The tree of the last force computation (positions have moved by one step since: the
        order only needs to be approximately spatial), so sorting costs a gather of every
        gas array and no tree build."""
        if self.tree is None or self.tree.perm.shape[0] != gas.n:
            return build_tree(gas.pos).perm
        return self.tree.perm

    def reorder(self, order) -> None:
        """The gas was permuted: the tree's indices and the pair lists refer to the old
        order."""
        super().reorder(order)
        self._lists_valid = False
        self.last_order = order
        ahead, self._next_tree = self._next_tree, None
        self.tree = ahead[1] if ahead is not None and np.array_equal(ahead[0], order) \
            else None

    def current_tree(self, gas):
        """The tree of the last pass refitted to the current positions when it holds the
        current particles (no reorder or reduction since), else a new one; kept as the
        stage's tree. A neighbour search on either is exact (hybrid.tree.refit_tree)."""
        if self.tree is None or self.tree.perm.shape[0] != gas.n:
            self.tree = build_tree(gas.pos)
        else:
            refit_tree(self.tree, gas.pos)
        return self.tree

    def tree_without(self, gas, keep):
        """A tree of the particles ``keep`` (int indices, ascending) at their current
        positions, kept for when the gas is reduced to them (``reorder(keep)`` adopts it):
        a sink's ledger sums their densities before the driver reduces the gas, and the
        force update after it (after_removal) needs the same tree: one build instead of
        two."""
        keep = np.asarray(keep, np.int64)
        tree = build_tree(np.ascontiguousarray(gas.pos[keep]))
        self._next_tree = (keep, tree)
        return tree

    @property
    def LOCAL_REMOVAL(self) -> bool:
        """Whether a sink's removal can be applied to the pairs it touches (before_removal):
        not with the averaged point-mass softening (every particle's point-mass grad-h
        term follows the BH's new mass) nor in a periodic box (density_neighbours takes
        open distances), and only once a force pass has given the signal speeds."""
        return (not self.point_mass_zeta and not self.box.any() and self.vsig is not None)

    def density_neighbours(self, gas, gone) -> np.ndarray:
        """(N,) bool: the particles, other than ``gone``, whose density sum holds one of
        the particles ``gone`` (|r_i - r_j| < 2 h_i): their h, rho, Omega, div v, curl v
        change when those leave; every other particle's stay (each sums only its own
        neighbours). O(N) per gone particle."""
        near = np.zeros(gas.n, np.bool_)
        two_h2 = (2.0 * gas.h) ** 2
        for j in gone:
            d = gas.pos - gas.pos[j]
            near |= np.einsum("ij,ij->i", d, d) < two_h2
        near[gone] = False
        return near

    def before_removal(self, gas, points, gone, near) -> None:
        """Take out of gas.acc, gas.du every pair force with a particle of ``gone`` or of
        ``near`` (both sides, the state of the last pass: hydro_subset_forces' pair terms
        are those of hydro_forces); after_removal adds those of ``near`` back at their new
        densities. The pairs of the other particles with each other do not change."""
        both = near.copy()
        both[np.asarray(gone, np.int64)] = True
        members = np.flatnonzero(both)
        self.current_tree(gas)   # (a resumed run: the pass's tree is not kept)
        acc, du = np.empty_like(gas.acc), np.empty_like(gas.du)
        self.subset(gas, points, SimpleNamespace(members=members, exclude=None), acc, du,
                    update=False)
        gas.acc -= acc
        gas.du -= du

    def after_removal(self, gas, points, near, keep) -> None:
        """The density of ``near`` summed again without the gone particles (h solved anew,
        zeta, EOS), then their pairs, both sides, added to gas.acc, gas.du. The signal
        speeds stay the last pass's (a gone neighbour's pair leaves a particle's limit
        shorter than a full pass would, until the next one)."""
        if not near.size:
            return
        acc, du = np.empty_like(gas.acc), np.empty_like(gas.du)
        self.subset(gas, points, SimpleNamespace(members=near, exclude=None, update=near),
                    acc, du, update=True)
        gas.acc += acc
        gas.du += du

    def compute(self, gas, points=None, hold_u=None) -> None:
        """Density (updating h), EOS, velocity derivatives, hydro accelerations and du/dt.

        Overwrites gas.acc with the hydro acceleration (gravity adds to it afterwards).
        ``hold_u(gas)``, when given, sets u from the new densities before the EOS (the
        adiabat held during a star's relaxation).
        """
        p = self.p
        self._lists_valid = False
        lists = self.list_arrays(gas.n)
        rho, omega, divv, curlv, tree = compute_density(
            gas.pos, gas.mass, gas.h, kid=self.kid, n_ngb=p.n_neighbours, hfloor=p.hfloor,
            hceiling=p.hceiling, law=p.h_law, box=self.box, vel=gas.vel,
            zeta=gas.zeta if self.self_gravity else None, lists=lists)
        if lists is not None and gas.n:
            longest = int(lists[1].max())
            if longest > self._row_len:
                # a row overflowed (h clamped to hfloor, or strongly unequal masses): walk
                # the tree this time, longer rows from the next pass on
                self._row_len = int(1.25 * longest) + 8
                lists = None
        self.tree = tree
        gas.rho, gas.omega, gas.divv, gas.curlv = rho, omega, divv, curlv
        self._add_point_mass_zeta(gas, points)
        periodic = self.box[self.box > 0]
        if periodic.size and 2.0 * gas.h.max() >= 0.5 * periodic.min():
            raise ValueError(f"kernel radius 2h = {2 * gas.h.max():.4g} reaches half the "
                             f"periodic box ({periodic.min():.4g}): widen the box or lower "
                             "sph.n_neighbours")
        if hold_u is not None:
            hold_u(gas)
        self.equation_of_state(gas)
        if self.vsig is None or self.vsig.shape[0] != gas.n:
            self.vsig = np.zeros(gas.n)
        hydro_forces(tree, gas.pos, gas.vel, gas.mass, gas.h, gas.rho, gas.omega, gas.pressure,
                     self._signal_speed(gas), gas.divv, gas.curlv, self.box, self.kid,
                     float(p.av_alpha), float(p.av_beta), bool(p.balsara), self.visc,
                     gas.acc, gas.du, self.vsig,
                     zeta=gas.zeta if self._use_zeta else None, lists=lists,
                     work=self._work if lists is not None else None)
        self._lists_valid = lists is not None

    def subset(self, gas, points, split, acc: np.ndarray, du: np.ndarray,
               update: bool = True) -> None:
        """The hydro forces of every pair with at least one of the Bridge's fast particles
        of a level (``split.members``, int indices) and none of a faster level
        (``split.exclude``, or None), both sides, into acc (N, 3) and du (N,)
        (hybrid.sph.forces.hydro_subset_forces; the rest of the pairs' force is the full
        force minus the levels' sum).

        With ``update`` the h, rho, Omega, div v, curl v (and zeta) and the EOS of the
        particles ``split.update`` (the members of every level ending the substep) are first
        brought to the current positions and u, on the last tree refitted to the current
        positions (the others keep the values of the last full pass): the
        Bridge's coupling substeps. Without it, the state of the last full pass is used."""
        members = split.members
        p = self.p
        if update:
            summed = split.update
            self._lists_valid = False  # positions and the members' h have moved on
            self.current_tree(gas)
            active = np.zeros(gas.n, np.bool_)
            active[summed] = True
            compute_density(gas.pos, gas.mass, gas.h, kid=self.kid, n_ngb=p.n_neighbours,
                            hfloor=p.hfloor, hceiling=p.hceiling, law=p.h_law, box=self.box, vel=gas.vel,
                            zeta=gas.zeta if self.self_gravity else None, tree=self.tree,
                            active=active, out=(gas.rho, gas.omega, gas.divv, gas.curlv))
            self._add_point_mass_zeta(gas, points, summed)
            self.equation_of_state(gas, summed)
        vsig = np.empty(gas.n)
        hydro_subset_forces(self.tree, members, gas.pos, gas.vel, gas.mass, gas.h, gas.rho,
                            gas.omega, gas.pressure, self._signal_speed(gas), gas.divv,
                            gas.curlv, self.box,
                            self.kid, float(p.av_alpha), float(p.av_beta), bool(p.balsara),
                            self.visc, acc, du, vsig,
                            zeta=gas.zeta if self._use_zeta else None, exclude=split.exclude)

    def _signal_speed(self, gas) -> np.ndarray:
        """The sound speed of the viscosity and the signal speed: the EOS's c_s, or with
        sph.viscosity = "starsmasher" StarSmasher's c^2 = 5/3 P / rho (balAV3.f's ``gam``,
        which it keeps at 5/3 whatever the EOS)."""
        if self.visc != VISCOSITY_IDS["starsmasher"]:
            return gas.cs
        return np.sqrt(5.0 / 3.0 * gas.pressure / gas.rho)

    def _add_point_mass_zeta(self, gas, points, idx=None) -> None:
        """With the averaged point-mass softening, the point masses' grad-h term in zeta
        (hybrid.sph.density.point_mass_zeta) of all particles, or of ``idx`` (the density
        pass just gave them the self-gravity's part, or nothing without self-gravity)."""
        if not self.point_mass_zeta or points is None:
            return
        if not self.self_gravity:
            if idx is None:
                gas.zeta[:] = 0.0
            else:
                gas.zeta[idx] = 0.0
        point_mass_zeta(gas.pos, gas.h, gas.rho, self.p.hfloor, self.p.hceiling,
                        points.positions(), points.masses(), self.kid, gas.zeta, idx,
                        law=self.p.h_law, mass=gas.mass, n_ngb=self.p.n_neighbours)

    def predict_density(self, gas, idx: np.ndarray, rho0: np.ndarray, h0: np.ndarray,
                        tau: float) -> None:
        """Drift the density and h of the particles ``idx`` a time tau past the full pass
        that gave them rho0, h0, by the rate of change of the summed density itself,
        d rho_i / dt = (1 / Omega_i) sum_j m_j v_ij . grad_i W_ij(h_i) = -rho_i div v_i /
        Omega_i (h_i following rho_i; Springel & Hernquist 2002 eq. 8, Price 2012 eq. 13):
        rho = rho0 exp(-div v tau / Omega), h = h0 exp(div v tau / 3 Omega) (h ~ rho^-1/3,
        clamped to [hfloor, hceiling]), then P and c_s from the EOS with the current u. For
        particles whose density is not summed again but whose pairs are (the fast
        particles' neighbours on the Bridge's substeps; Gadget-2 drifts its inactive
        particles the same way, Springel 2005 sec. 5): with the values of the full pass
        their pair terms would lag by O(tau)."""
        self._lists_valid = False
        dv = gas.divv[idx] * tau / gas.omega[idx]
        gas.rho[idx] = rho0 * np.exp(-dv)
        if self.p.h_law == "limited":
            slope = h_log_slope(h0, rho0, gas.mass[idx], self.p.n_neighbours, self.p.hfloor,
                                "limited")
            gas.h[idx] = h0 * np.exp(slope * dv)
        else:
            gas.h[idx] = np.clip(h0 * np.exp(dv / 3.0), self.p.hfloor, self.p.hceiling)
        self.equation_of_state(gas, idx)

    def equation_of_state(self, gas, members: np.ndarray | None = None) -> None:
        """P and c_s from rho and u (of the members only, when given)."""
        if members is not None:
            rho, u, mu = gas.rho[members], gas.u[members], gas.mu[members]
            pressure, cs = np.empty(rho.shape[0]), np.empty(rho.shape[0])
            if self.eos.kind == "ideal":
                ideal_eos(rho, u, float(self.eos.gamma), pressure, cs)
            else:
                ideal_radiation_eos(rho, u, mu, self.k_over_mh, self.a_rad, pressure, cs,
                                    np.empty(rho.shape[0]))
            gas.pressure[members] = pressure
            gas.cs[members] = cs
            return
        if self.eos.kind == "ideal":
            ideal_eos(gas.rho, gas.u, float(self.eos.gamma), gas.pressure, gas.cs)
        else:
            if self.temperature is None or self.temperature.shape[0] != gas.n:
                self.temperature = np.zeros(gas.n)
            ideal_radiation_eos(gas.rho, gas.u, gas.mu, self.k_over_mh, self.a_rad,
                                gas.pressure, gas.cs, self.temperature)

    def particle_timesteps(self, gas, acc=None) -> np.ndarray:
        """Each particle's step: C min(h / v_sig, sqrt(h / |a|), u / |du/dt| where
        du/dt < 0), C = sph.courant; ``acc`` is the acceleration the force limit sees
        (default gas.acc)."""
        h = gas.h
        acc = gas.acc if acc is None else acc
        amag = np.sqrt(np.einsum("ij,ij->i", acc, acc))
        dt = np.minimum(h / np.maximum(self.vsig, 1e-300),
                        np.sqrt(h / np.maximum(amag, 1e-300)))
        # only cooling limits the step: heating cannot drive u negative
        cooling = gas.du < 0.0
        dt[cooling] = np.minimum(dt[cooling], gas.u[cooling] / -gas.du[cooling])
        return self.p.courant * dt

    def starsmasher_timesteps(self, gas, acc, cn1: float, cn2: float, cn3: float,
                              cn4: float) -> np.ndarray:
        """Each particle's step by StarSmasher's SPH limits (timestep.sph = "starsmasher":
        tstep.f's 1 / (1/dt1 + 1/dt2 + 1/dt3 + 1/dt4); hybrid.sph.timestep), ``acc`` the
        whole acceleration, on the last density pass's pair lists where they still hold."""
        p = self.p
        return starsmasher_sph_timesteps(gas, acc, self.kid, p.av_alpha, p.av_beta, cn1, cn2,
                                         cn3, cn4, box=self.box, lists=self.pair_lists())

    def timestep(self, gas, acc=None) -> float:
        """Global step: the smallest of particle_timesteps (Courant C h / v_sig, force
        C sqrt(h / |a|), energy C u / |du/dt| where du/dt < 0; C = sph.courant). ``acc`` is
        the acceleration the force limit sees (default gas.acc: hydro and self-gravity; the
        Bridge adds the point masses' pull)."""
        return float(self.particle_timesteps(gas, acc).min())


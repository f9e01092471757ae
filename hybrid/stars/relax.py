"""Relaxation of an SPH star in isolation (a star's set-up, before any run).

Lucy (1977) style damping: KDK steps of hydro + self-gravity with each particle held on its
adiabat (hybrid.stars.build.Adiabat, so relaxation neither heats nor cools the star) and the
velocities damped, v <- v exp(-dt / tau), tau = star.relax_damping_tdyn t_dyn, until
E_kin / |E_pot| < star.relax_tolerance or star.relax_time_tdyn dynamical times have passed.
A point-mass core (star.core_mass) is held at the origin and pulls on the gas throughout.
The steps are Courant-limited with star.relax_courant (the damped relaxation need not be
time-accurate). Relaxed stars are cached by hybrid.stars.build.
"""
from __future__ import annotations

import math
import time
from dataclasses import replace

import numpy as np

from hybrid.gravity.point_mass import point_mass_forces
from hybrid.gravity.self_gravity import SelfGravity
from hybrid.scene import GravityParams, SPHParams
from hybrid.sph.hydro import Hydro
from hybrid.units import get_units

__all__ = ["relax"]


def relax(scene, gas, adiabat, *, log=None):
    """Relax the SPH star ``gas`` of ``scene`` (module docstring); the star is re-centred
    at rest at the end. Returns (gas, info) with info: t_relax, t_relax_tdyn, steps,
    ekin_over_epot, converged, wall_s."""
    st = scene.star
    units = get_units(scene.units.constants)
    # the steps' Courant factor is star.relax_courant, not the run's sph.courant: the
    # relaxed star (and the cache key, hybrid.stars.build) does not depend on the latter
    sph = replace(scene.sph or SPHParams(), courant=st.relax_courant)
    hydro = Hydro(sph, scene.eos, units, self_gravity=True)
    gravity = SelfGravity(scene.gravity or GravityParams(), hydro.kid, hydro)
    t_dyn = math.sqrt(st.radius**3 / st.mass)
    tau = st.relax_damping_tdyn * t_dyn
    t_max = st.relax_time_tdyn * t_dyn
    wall0 = time.perf_counter()

    core = None
    if st.core_mass > 0:
        # the softened core sits at the origin (the star's centre) throughout the relaxation
        core = (np.zeros((1, 3)), np.array([st.core_mass]), np.array([st.core_softening]))
    e_core = [0.0]

    def forces():
        hydro.compute(gas, hold_u=adiabat.hold)
        gravity.compute(gas)
        if core is not None:
            e_core[0] = point_mass_forces(gas.pos, gas.mass, *core, hydro.kid, gas.acc)[2]

    forces()
    t, steps, ratio = 0.0, 0, math.inf
    while t < t_max:
        dt = hydro.timestep(gas)
        if dt < scene.run.dt_floor:
            raise FloatingPointError(f"relaxation: timestep {dt:.3e} below run.dt_floor")
        # tree order (neighbour walks read memory in sequence); the adiabat follows
        order = hydro.spatial_order(gas)
        gas.reorder(order)
        hydro.reorder(order)
        gravity.reorder(order)
        adiabat.s = adiabat.s[order]
        gas.vel += 0.5 * dt * gas.acc
        gas.pos += dt * gas.vel
        forces()
        gas.vel += 0.5 * dt * gas.acc
        t += dt
        steps += 1
        e_kin = gas.kinetic_energy()
        ratio = e_kin / abs(gravity.last_pass_energy(gas) + e_core[0])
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
            "wall_s": time.perf_counter() - wall0}
    if log is not None:
        log(f"relax: done after {steps} steps, {t / t_dyn:.2f} t_dyn, E_kin/|E_pot| = "
            f"{ratio:.2e}, {info['wall_s']:.1f} s")
    return gas, info

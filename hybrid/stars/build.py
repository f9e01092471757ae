"""Build an SPH star from its [star] section: profile -> stretch-mapped hcp particles ->
internal energy and mu from the profile -> relaxation (cached on disk).

Relaxed stars are cached under ``$HYBRID_CACHE`` (default ``~/.cache/hybrid``)/stars, keyed by
a hash of everything that defines them: the profile data, mass, radius, N, kernel,
n_neighbours, hfloor/hceiling, EOS, gravity settings, relaxation settings, and the source of
every module of hybrid that this one reaches through its imports (hybrid.imports), so a
change to the placement, hydro, gravity or relaxation code relaxes the star again. A scene
therefore never relaxes the same star twice, and neither a changed setting nor changed
code reuses a stale star.
"""
from __future__ import annotations

import hashlib
import json
import os
from pathlib import Path

import h5py
import numpy as np

from hybrid.io.atomic import atomic_path
from hybrid.scene import EOSParams, GravityParams, SceneError, SPHParams
from hybrid.sph.density import h_from_density
from hybrid.sph.eos import temperature_from_pressure, entropy_gas_radiation_np
from hybrid.state import GasState
from hybrid.stars.placement import hcp_ball, stretch_map, uniform_map
from hybrid.stars.profiles import load_profile

__all__ = ["build_star", "Adiabat", "cache_dir", "code_digest"]


def code_digest() -> str:
    """sha256 of the source of every hybrid module a star's build and relaxation reach."""
    from hybrid.imports import source_digest

    return source_digest([__name__])


def cache_dir() -> Path:
    return Path(os.environ.get("HYBRID_CACHE", Path.home() / ".cache" / "hybrid")) / "stars"


class Adiabat:
    """Holds each particle on its initial adiabat: u_i = A_i rho_i^(gamma-1) / (gamma-1)
    (ideal gas) or u(rho_i, s_i) (gas + radiation). Lagrangian: the entropy profile moves
    with the particles, so relaxation cannot heat or cool the star."""

    def __init__(self, eos: EOSParams, units, rho, pressure, mu):
        self.eos = eos
        self.kmh = units.temperature_factor()
        self.a_rad = units.a_rad_code()
        if eos.kind == "ideal":
            self.s = pressure / rho**eos.gamma
        else:
            t = temperature_from_pressure(rho, pressure, mu, self.kmh, self.a_rad)
            self.s = entropy_gas_radiation_np(rho, t, mu, self.kmh, self.a_rad)

    def u0(self, rho, pressure, mu):
        """u on the adiabat at the profile's (rho, P)."""
        if self.eos.kind == "ideal":
            return pressure / ((self.eos.gamma - 1.0) * rho)
        from hybrid.sph.eos import u_on_adiabat

        u = np.empty_like(rho)
        u_on_adiabat(rho, self.s, mu, self.kmh, self.a_rad, u)
        return u

    def hold(self, gas) -> None:
        """Set gas.u from gas.rho on each particle's adiabat."""
        if self.eos.kind == "ideal":
            g = self.eos.gamma
            gas.u[:] = self.s * gas.rho ** (g - 1.0) / (g - 1.0)
        else:
            from hybrid.sph.eos import u_on_adiabat

            u_on_adiabat(gas.rho, self.s, gas.mu, self.kmh, self.a_rad, gas.u)


def _key(scene, profile) -> str:
    st = scene.star
    parts = {
        "profile": profile.digest(), "mass": st.mass, "radius": st.radius,
        "n": st.n_particles, "placement": st.placement,
        # sph.courant is the run's: the relaxation steps by star.relax_courant
        "sph": {k: v for k, v in _asdict(scene.sph or SPHParams()).items() if k != "courant"},
        "core": [st.core_mass, st.core_softening],
        "eos": _asdict(scene.eos or EOSParams()),
        "gravity": _asdict(scene.gravity or GravityParams()),
        "relax": [st.relax_time_tdyn, st.relax_tolerance, st.relax_damping_tdyn,
                  st.relax_courant],
        "units": scene.units.constants, "code": code_digest(),
    }
    blob = json.dumps(parts, sort_keys=True, default=str).encode()
    return hashlib.sha256(blob).hexdigest()[:20]


def _asdict(section):
    import dataclasses

    return dataclasses.asdict(section)


def place_star(scene, units):
    """(gas, profile, adiabat) of the unrelaxed star centred at rest at the origin."""
    st = scene.star
    try:
        profile = load_profile(st, scene.profile_path(), units)
    except ValueError as exc:
        if scene.profile_path() is not None:
            raise                       # ProfileError: the CLI names star.profile
        raise SceneError("star.polytrope_n", str(exc)) from None
    for key, want, got in (("star.mass", st.mass, profile.mass),
                           ("star.radius", st.radius, profile.radius)):
        if abs(got / want - 1) > 0.01:
            raise SceneError(key, f"got {want:g}, but the profile {profile.source} has "
                             f"{got:.5g}: they must agree to 1%")
    sph = scene.sph or SPHParams()
    if st.core_mass > 0:
        from hybrid.kernels import KERNEL_IDS
        from hybrid.stars.core import core_envelope

        # the gas around a softened point-mass core, in equilibrium with it
        profile = core_envelope(profile, st.core_mass, st.core_softening,
                                KERNEL_IDS[sph.kernel])
    if st.placement == "uniform_number":
        pos, mass = uniform_map(hcp_ball(st.n_particles), profile)
    else:
        pos = stretch_map(hcp_ball(st.n_particles), profile)
        mass = np.full(len(pos), profile.mass / len(pos))
    r = np.linalg.norm(pos, axis=1)
    rho, p, mu = profile.at(r)
    eos = scene.eos or EOSParams()
    adiabat = Adiabat(eos, units, rho, p, mu)
    gas = GasState(pos=pos, vel=np.zeros_like(pos), mass=mass, u=adiabat.u0(rho, p, mu),
                   h=h_from_density(mass, rho, sph.n_neighbours, sph.hfloor, sph.hceiling,
                                    sph.h_law), rho=rho, mu=mu)
    return gas, profile, adiabat


# the arrays of a relaxed star kept in the cache (the rest follow from one force evaluation)
CACHED = ("pos", "vel", "mass", "u", "h", "rho", "mu")


def build_star(scene, units, *, use_cache: bool = True, log=print):
    """The (relaxed, if star.relax) star of the scene, from the cache when it is there.
    Returns (gas, profile, info) with info a dict about the relaxation."""
    gas, profile, adiabat = place_star(scene, units)
    if not scene.star.relax:
        return gas, profile, {"relaxed": False}
    key = _key(scene, profile)
    path = cache_dir() / f"star_{key}.h5"
    if use_cache and path.is_file():
        with h5py.File(path, "r") as f:
            arrays = {k: f[k][...] for k in CACHED}
            info = json.loads(f.attrs["info"])
        info["cached"] = str(path)
        return GasState(**arrays), profile, info
    from hybrid.stars.relax import relax

    gas, info = relax(scene, gas, adiabat, log=log)
    info["relaxed"] = True
    # hand over exactly what the cache holds (same arrays, same order, IDs 1..N), so a run
    # is the same whether its star was relaxed just now or read from the cache
    gas = GasState(**{k: getattr(gas, k) for k in CACHED})
    if use_cache:
        path.parent.mkdir(parents=True, exist_ok=True)
        with atomic_path(path) as tmp:
            with h5py.File(tmp, "w") as f:
                for k in CACHED:
                    f[k] = getattr(gas, k)
                f.attrs["info"] = json.dumps(info)
                f.attrs["source"] = profile.source
    return gas, profile, info

"""SPH density (h-rho, grad-h, limited h) and forces (conservation, pressure gradient)."""
import math

import numpy as np
import pytest

from hybrid.initial import _lattice
from hybrid.sph.density import compute_density, h_from_density
from hybrid.sph.hydro import Hydro
from hybrid.scene import SPHParams
from hybrid.state import GasState
from hybrid.units import get_units

KID = 0
N_NGB = 128


def _box(n=16, ny=8):
    dx = 1.0 / n
    pos = _lattice(n, ny, ny, dx, (-0.5, -ny * dx / 2, -ny * dx / 2))
    return pos, dx, np.array([1.0, ny * dx, ny * dx])


def test_uniform_lattice_density_and_h_rho_relation():
    pos, dx, box = _box()
    mass = np.full(len(pos), dx**3)
    h = np.full(len(pos), 1.0 * dx)
    rho, omega, *_ = compute_density(pos, mass, h, kid=KID, n_ngb=N_NGB, box=box)
    assert np.allclose(rho, 1.0, rtol=5e-3), "density of a unit-density lattice"
    # every h solves (4/3) pi (2h)^3 rho = N_ngb m
    assert np.allclose(h, h_from_density(mass, rho, N_NGB), rtol=1e-8)
    assert np.all((omega > 0.8) & (omega < 1.2))


def test_limited_h_clamps_to_floor_and_ceiling():
    pos, dx, box = _box()
    mass = np.full(len(pos), dx**3)
    h_free = np.full(len(pos), dx)
    compute_density(pos, mass, h_free, kid=KID, n_ngb=N_NGB, box=box)
    for lim in (dict(hfloor=1.2 * h_free.max()), dict(hceiling=0.8 * h_free.min())):
        h = np.full(len(pos), dx)
        rho, omega, *_ = compute_density(pos, mass, h, kid=KID, n_ngb=N_NGB, box=box, **lim)
        expected = lim.get("hfloor", lim.get("hceiling"))
        assert np.allclose(h, expected, rtol=1e-12)
        assert np.all(omega == 1.0), "a clamped h does not follow rho: Omega = 1"


def _random_gas(seed=3, n=600):
    rng = np.random.default_rng(seed)
    pos = rng.normal(size=(n, 3)) * np.array([1.0, 0.6, 0.4])
    vel = rng.normal(size=(n, 3)) * 0.3
    mass = rng.uniform(0.5, 1.5, n) / n
    u = rng.uniform(0.5, 2.0, n)
    return GasState(pos=pos, vel=vel, mass=mass, u=u, h=np.full(n, 0.3))


@pytest.mark.parametrize("viscosity", ["standard", "signal"])
def test_momentum_and_energy_are_conserved_pairwise(viscosity):
    gas = _random_gas()
    hy = Hydro(SPHParams(viscosity=viscosity, n_neighbours=64), None, get_units("iau"))
    hy.compute(gas)
    force = gas.mass[:, None] * gas.acc
    scale = np.abs(force).sum(axis=0)
    assert np.all(np.abs(force.sum(axis=0)) < 1e-13 * scale), "total force"
    # dE/dt = sum m (v . a + du/dt) = 0 exactly for the SPH equations (with viscosity)
    de = np.sum(gas.mass * (np.einsum("ij,ij->i", gas.vel, gas.acc) + gas.du))
    de_scale = np.sum(gas.mass * (np.abs(np.einsum("ij,ij->i", gas.vel, gas.acc))
                                  + np.abs(gas.du)))
    assert abs(de) < 1e-12 * de_scale, "energy rate"
    assert np.sum(gas.mass * gas.du) > -de_scale  # sanity: finite


def test_pressure_gradient_acceleration():
    pos, dx, box = _box(32, 8)
    eps = 0.1
    u = 1.5 * (1 + eps * np.sin(2 * np.pi * pos[:, 0]))
    gas = GasState(pos=pos, vel=np.zeros_like(pos), mass=dx**3, u=u, h=1.2 * dx)
    Hydro(None, None, get_units("iau"), box=box).compute(gas)
    exact = -(2 / 3) * 1.5 * eps * 2 * np.pi * np.cos(2 * np.pi * pos[:, 0])
    slope = np.polyfit(exact, gas.acc[:, 0], 1)[0]
    assert slope == pytest.approx(1.0, abs=0.02), "a = -grad P / rho"
    assert np.max(np.abs(gas.acc[:, 1:])) < 1e-10

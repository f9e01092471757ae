"""timestep.sph = "starsmasher": each gas particle's step against a plain numpy transcription
of StarSmasher's tstep.f (the harmonic sum of dt1-dt4), balAV3.f's uijmax and advance.f90's
vdotsm (the smoothed acceleration), cubic spline, on random particles with given rho, Omega,
P, u, du/dt, div v, curl v and accelerations; and the Bridge's step taken from it."""
import math
from types import SimpleNamespace

import numpy as np
import pytest

from hybrid import Scene, Simulation
from hybrid.kernels import KERNEL_IDS
from hybrid.sph.timestep import OFF, _rows_from_tree, starsmasher_sph_timesteps


def _w(r, h):
    """StarSmasher's wtab / h^3: the cubic spline W = w(r/h) / (pi h^3), support 2h."""
    q = r / h
    w = np.where(q < 1.0, 1.0 - 1.5 * q * q + 0.75 * q**3,
                 np.where(q < 2.0, 0.25 * (2.0 - q) ** 3, 0.0))
    return w / (math.pi * h**3)


def _tstep(x, v, a, m, h, rho, omega, p, u, udot, divv, curlv, alpha, beta, cn):
    """tstep.f's dt_i for every particle (SPH particles: u != 0), with balAV3.f's uijmax
    and vdotsm's smoothed acceleration, neighbours r_ij < 2 h_i (vdotsm's list includes i)."""
    cn1, cn2, cn3, cn4 = cn
    n = len(m)
    f = 1.0 / omega
    por2 = p / rho**2
    c = np.sqrt(5.0 / 3.0 * por2 * rho)
    fb = np.abs(divv) / (np.abs(divv) + np.abs(curlv) + 0.00001 * c / h)
    alpha1, beta1 = -2.0 * alpha, 2.0 * beta
    dt = np.empty(n)
    for i in range(n):
        d = x[i] - x
        r2 = (d * d).sum(axis=1)
        near = r2 < 4.0 * h[i] ** 2
        uijmax = 0.0
        for j in np.flatnonzero(near & (np.arange(n) != i)):
            divin = d[j] @ (v[i] - v[j])
            pijin = 0.0
            if divin < 0.0:
                udbij = divin / (c[i] * math.sqrt(r2[j])) * fb[i]
                pijin = f[i] * por2[i] * (alpha1 + beta1 * udbij) * udbij
            uijmax = max(uijmax, (f[i] * por2[i] + 0.5 * pijin) * rho[i])
        wj = m[near] * _w(np.sqrt(r2[near]), h[i])
        asm = (wj[:, None] * a[near]).sum(axis=0) / rho[i]
        da = np.linalg.norm(a[i] - asm)
        dt1 = cn1 * h[i] / math.sqrt(uijmax)
        dt2 = cn2 * h[i] ** 0.5 / da**0.5
        dt3 = cn3 * u[i] / abs(udot[i])
        dt4 = cn4 * math.sqrt(uijmax) / da
        dt[i] = 1.0 / (1.0 / dt1 + 1.0 / dt2 + 1.0 / dt3 + 1.0 / dt4)
    return dt


def _gas(seed, n=300):
    rng = np.random.default_rng(seed)
    g = SimpleNamespace(n=n)
    g.pos = rng.uniform(-1.0, 1.0, (n, 3))
    g.vel = rng.normal(0.0, 1.0, (n, 3))
    g.mass = rng.uniform(0.5, 1.5, n) / n
    # every particle has neighbours (in StarSmasher h always finds some: with uijmax = 0
    # tstep.f's dt4 would be 0; hybrid drops dt1 and dt4 there instead)
    g.h = rng.uniform(0.25, 0.45, n)
    g.rho = rng.uniform(0.5, 2.0, n)
    g.omega = rng.uniform(0.8, 1.2, n)
    g.pressure = rng.uniform(0.1, 1.0, n)
    g.u = rng.uniform(0.5, 2.0, n)
    g.du = rng.normal(0.0, 3.0, n)
    g.divv = rng.normal(0.0, 2.0, n)
    g.curlv = rng.uniform(0.0, 2.0, n)
    acc = rng.normal(0.0, 5.0, (n, 3))
    return g, acc


@pytest.mark.parametrize("cn", [(0.5, 0.06, 0.06, 1e30),     # init.f's defaults
                                (0.1, 1e30, 0.01, 1e30),     # the thesis's collision runs
                                (0.3, 0.2, 0.05, 0.7)])      # every term on
@pytest.mark.parametrize("seed", [1, 2])
def test_starsmasher_sph_step_equals_tstep(seed, cn):
    g, acc = _gas(seed)
    alpha, beta = 1.0, 2.0
    got = starsmasher_sph_timesteps(g, acc, KERNEL_IDS["cubic_spline"], alpha, beta, *cn)
    want = _tstep(g.pos, g.vel, acc, g.mass, g.h, g.rho, g.omega, g.pressure, g.u, g.du,
                  g.divv, g.curlv, alpha, beta, cn)
    assert np.all(np.isfinite(got))
    np.testing.assert_allclose(got, want, rtol=1e-12)
    # the density pass's lists (j != i inside 2 h_i) give the same as the tree's
    lists = _rows_from_tree(g.pos, g.h, np.zeros(3))
    again = starsmasher_sph_timesteps(g, acc, KERNEL_IDS["cubic_spline"], alpha, beta, *cn,
                                      lists=lists)
    np.testing.assert_array_equal(again, got)


def test_starsmasher_sph_step_at_rest_is_cn1_h_over_sound_speed():
    """Gas at rest, no acceleration, no heating: dt = cn1 h / sqrt(P / (Omega rho)), i.e.
    cn1 h sqrt(gamma) / c for Omega = 1; cn2 and cn4 terms vanish with |a - abar| = 0."""
    g, acc = _gas(3)
    g.pos[0] = (5.0, 5.0, 5.0)   # one particle with no neighbour
    g.vel[:] = 0.0
    g.du[:] = 0.0
    acc[:] = 0.0
    got = starsmasher_sph_timesteps(g, acc, KERNEL_IDS["cubic_spline"], 1.0, 2.0,
                                    0.3, 0.06, 0.06, 0.5)
    alone = np.array([not np.any((np.linalg.norm(g.pos - g.pos[i], axis=1) < 2 * g.h[i])
                                 & (np.arange(g.n) != i)) for i in range(g.n)])
    want = 0.3 * g.h / np.sqrt(g.pressure / (g.omega * g.rho))
    np.testing.assert_allclose(got[~alone], want[~alone], rtol=1e-14)
    assert alone[0] and np.all(np.isinf(got[alone]))   # no neighbour, no limit


def test_off_switches_a_term_off():
    g, acc = _gas(4)
    kid = KERNEL_IDS["cubic_spline"]
    a = starsmasher_sph_timesteps(g, acc, kid, 1.0, 2.0, 0.3, OFF, 0.05, OFF)
    b = starsmasher_sph_timesteps(g, acc, kid, 1.0, 2.0, 0.3, math.inf, 0.05, math.inf)
    c = starsmasher_sph_timesteps(g, acc, kid, 1.0, 2.0, 0.3, 0.06, 0.05, OFF)
    np.testing.assert_array_equal(a, b)
    assert np.all(c <= a) and np.any(c < a)


@pytest.mark.parametrize("dynamical", [False, True])
def test_bridge_takes_the_starsmasher_step(scenes_dir, dynamical):
    """thesis_starsmasher.toml (timestep.sph and proximity = "starsmasher", one global
    step): each step is the smallest of the two StarSmasher limits at the state the split
    saw (the closing force evaluation), as tstep.f's global dt; with
    timestep.dynamical_limit the compact-object limit is asked for the well's time too."""
    scene = Scene.from_toml(scenes_dir / "thesis_starsmasher.toml").with_overrides(
        ["star.n_particles=300", "star.relax=false", "run.t_end=0.05",
         "output.diagnostics_dt=0.05", f"timestep.dynamical_limit={str(dynamical).lower()}"])
    assert scene.timestep.sph == "starsmasher" and scene.timestep.proximity == "starsmasher"
    sim = Simulation(scene)
    seen = {}

    def spy(label, obj):
        inner = obj.starsmasher_timesteps

        def wrapped(*a, **k):
            seen[label] = out = inner(*a, **k)
            seen[label + " kw"] = k
            return out
        obj.starsmasher_timesteps = wrapped

    spy("sph", sim.hydro)
    spy("co", sim.coupling)
    for _ in range(5):
        sim.step()
        assert sim.bridge.state.dt_next == min(seen["sph"].min(), seen["co"].min())
        assert seen["co kw"].get("dynamical") is dynamical
    assert "StarSmasher's SPH limits" in sim.bridge.describe()
    assert ("timestep.dynamical_limit" in sim.bridge.describe()) is dynamical

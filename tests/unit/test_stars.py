"""Stellar profiles (Lane-Emden, TWIN table, MESA), stretch-mapped placement, adiabats."""
import numpy as np
import pytest

from hybrid.analytic.lane_emden import lane_emden
from hybrid.scene import EOSParams
from hybrid.sph.eos import temperature_from_pressure, u_gas_radiation
from hybrid.stars.build import Adiabat
from hybrid.stars.placement import hcp_ball, stretch_map
from hybrid.stars.profiles import ProfileError, polytrope_profile, read_mesa, read_twin
from hybrid.units import get_units


@pytest.mark.parametrize("n, xi1, mass", [(1.0, np.pi, np.pi), (1.5, 3.65375, 2.71406),
                                         (3.0, 6.89685, 2.01824)])
def test_lane_emden_surface_and_mass(n, xi1, mass):
    # Chandrasekhar (1939) Table 4: xi_1 and -xi_1^2 theta'(xi_1)
    xi, th, dth, x1 = lane_emden(n)
    assert x1 == pytest.approx(xi1, abs=2e-5)
    assert -x1**2 * dth[-1] == pytest.approx(mass, abs=2e-5)


def test_polytrope_profile_is_in_hydrostatic_equilibrium():
    p = polytrope_profile(3.0, 8.0, 3.821)
    assert p.mass == 8.0 and p.radius == pytest.approx(3.821)
    r, m, rho, pr = p.r[1:-1], p.m[1:-1], p.rho[1:-1], p.pressure[1:-1]
    dpdr = np.gradient(p.pressure, p.r)[1:-1]
    inner = m < 0.99 * p.mass
    assert np.allclose(dpdr[inner], -m[inner] * rho[inner] / r[inner]**2, rtol=2e-3)


def test_twin_table_reads_the_thesis_star(twin_profile):
    prof = read_twin(twin_profile, get_units("starsmasher"))
    assert prof.mass == pytest.approx(8.0, rel=1e-4)
    assert prof.radius == pytest.approx(3.8215, rel=1e-4)
    assert np.all(np.diff(prof.m) >= 0) and np.all(prof.rho > 0)
    assert 0.6 < prof.mu.min() < prof.mu.max() < 0.7  # X ~ 0.63-0.70, fully ionised


def test_mesa_profile_reader(tmp_path):
    r = np.linspace(3.0, 0.01, 50)   # MESA lists the surface first
    m = 2.0 * (r / 3.0) ** 2
    rows = "\n".join(f"{a:.6e} {b:.6e} {np.log10(1e-2 / b):.6e} {np.log10(1e15 / b):.6e} 0.7 0.28"
                     for a, b in zip(m, r))
    f = tmp_path / "profile1.data"
    f.write_text("1 2\nmodel_number star_age\n1 1e6\n\n1 2 3 4 5 6\n"
                 "mass radius logRho logP x_mass_fraction_H y_mass_fraction_He\n" + rows)
    prof = read_mesa(f, get_units("iau"))
    assert prof.r[0] == 0 and prof.radius == pytest.approx(3.0 * 6.957e10 / 6.957e10)
    assert prof.mass == pytest.approx(2.0 * 1.98847e33 / get_units("iau").msun_g)
    assert prof.mu[-1] == pytest.approx(1 / (2 * 0.7 + 0.75 * 0.28 + 0.5 * 0.02))
    bad = tmp_path / "bad.data"
    bad.write_text("x\n")
    with pytest.raises(ProfileError):
        read_mesa(bad, get_units("iau"))


@pytest.mark.parametrize("source", ["polytrope", "twin"])
def test_placement_reaches_the_surface(source, request):
    if source == "twin":
        prof = read_twin(request.getfixturevalue("twin_profile"), get_units("starsmasher"))
    else:
        prof = polytrope_profile(3.0, 8.0, 3.821)
    n = 3000
    ball = hcp_ball(n)
    assert ball.shape == (n, 3)
    assert np.allclose(ball.mean(axis=0), 0.0, atol=1e-12)
    pos = stretch_map(ball, prof)
    r = np.sort(np.linalg.norm(pos, axis=1))
    # the radius enclosing a fraction f of the (equal-mass) particles against the profile's;
    # measured 2026-12-16 at 093a9b7 (polytrope / TWIN): 3.6e-4 / 3.2e-4 at f = 0.5,
    # 2.4e-3 / 2.3e-3 at 0.9, 1.35e-2 / 1.40e-2 at 0.99 (the lattice's last shell)
    for f, tol in ((0.5, 1e-3), (0.9, 6e-3), (0.99, 3e-2)):
        assert r[int(f * n) - 1] == pytest.approx(prof.radius_enclosing(f), rel=tol), f


def test_adiabat_reproduces_the_profile_pressure_with_radiation():
    units = get_units("iau")
    kmh, a = units.temperature_factor(), units.a_rad_code()
    rho = np.array([1e-6, 1e-3, 1.0, 3.0])
    t = np.array([3e-5, 1e-3, 2e-3, 5e-3]) / kmh * 1e-3  # a few 1e4..1e7 K
    mu = np.full(4, 0.62)
    p = rho * kmh * t / mu + a * t**4 / 3
    assert np.allclose(temperature_from_pressure(rho, p, mu, kmh, a), t, rtol=1e-12)
    ad = Adiabat(EOSParams(kind="ideal+radiation"), units, rho, p, mu)
    assert np.allclose(ad.u0(rho, p, mu), u_gas_radiation(rho, t, mu, kmh, a), rtol=1e-10)


def test_core_envelope_is_in_equilibrium_with_the_softened_core():
    from hybrid.kernels import force_factor
    from hybrid.stars.core import GAMMA_INNER, core_envelope

    prof = polytrope_profile(3.0, 8.0, 3.821)
    m_c, eps = 1.0, 0.5
    env = core_envelope(prof, m_c, eps, 0)
    assert env.mass == pytest.approx(8.0 - m_c, rel=1e-6)
    assert env.m[0] == 0.0 and np.all(np.diff(env.m) >= 0)
    r_c = float(env.source.split("inside ")[1].split()[0])
    assert r_c >= 2 * eps
    # outside r_c the profile is untouched; inside, gas + softened core are in HSE
    out = env.r > r_c * 1.001
    np.testing.assert_allclose(env.rho[out], np.interp(env.r[out], prof.r, prof.rho))
    inside = (env.r > 0.05) & (env.r < 0.95 * r_c)
    r = env.r[inside]
    g = np.interp(r, env.r, env.m) / r**2 + m_c * np.array([force_factor(x, eps, 0) * x
                                                            for x in r])
    dpdr = np.gradient(env.pressure, env.r)[inside]
    np.testing.assert_allclose(dpdr, -env.rho[inside] * g, rtol=2e-3)
    # isentropic inside (P / rho^Gamma constant)
    k = env.pressure[inside] / env.rho[inside] ** GAMMA_INNER
    assert np.ptp(k) / k.mean() < 1e-8


def test_core_that_does_not_fit_names_the_key():
    from hybrid.scene import SceneError
    from hybrid.stars.core import core_envelope

    prof = polytrope_profile(3.0, 8.0, 3.821)
    with pytest.raises(SceneError) as err:
        core_envelope(prof, 1.0, 1.0, 0)  # kernel 2 Rsun wider than the rebuilt centre
    assert err.value.key == "star.core_softening"


def test_star_cache_key_follows_the_code(tmp_path):
    """The relaxed-star cache key covers the source of every module the build reaches: an
    edit to the hydro forces changes it, an edit to the command line does not."""
    import shutil

    from hybrid.imports import PACKAGE_DIR, dependencies, source_digest

    reached = dependencies(["hybrid.stars.build"])
    for m in ("hybrid.sph.forces", "hybrid.sph.density", "hybrid.sph.eos",
              "hybrid.stars.placement", "hybrid.stars.profiles"):
        assert m in reached, m
    assert "hybrid.cli" not in reached
    copy = tmp_path / "hybrid"
    shutil.copytree(PACKAGE_DIR, copy, ignore=shutil.ignore_patterns("__pycache__"))
    before = source_digest(["hybrid.stars.build"], copy)
    assert before == source_digest(["hybrid.stars.build"])
    with open(copy / "cli.py", "a") as f:
        f.write("\n# an edit that cannot change a star\n")
    assert source_digest(["hybrid.stars.build"], copy) == before
    with open(copy / "sph" / "forces.py", "a") as f:
        f.write("\n# an edit to the hydro\n")
    assert source_digest(["hybrid.stars.build"], copy) != before


def test_star_cache_key_includes_the_code(monkeypatch, scenes_dir):
    import hybrid.stars.build as build
    from hybrid.scene import Scene
    from hybrid.stars.profiles import polytrope_profile

    scene = Scene.from_toml(scenes_dir / "star.toml")
    prof = polytrope_profile(3.0, 8.0, 3.821)
    key = build._key(scene, prof)
    monkeypatch.setattr(build, "code_digest", lambda: "edited")
    assert build._key(scene, prof) != key


def test_uniform_number_placement_weights_masses_by_density():
    """star.placement = "uniform_number" (StarSmasher's equalmass = 0): an unstretched hcp
    ball with m_i ~ rho(r_i), summing to M; the mass radii follow the profile (measured
    2026-12-17, n = 3 polytrope, N = 3000: 1.0e-3 at f = 0.5, 3.5e-3 at 0.9, 1.1e-3 at
    0.99; the dense centre holds few particles, so f = 0.1 is 6% off)."""
    from hybrid.stars.placement import uniform_map

    prof = polytrope_profile(3.0, 8.0, 3.821)
    pos, m = uniform_map(hcp_ball(3000), prof)
    r = np.linalg.norm(pos, axis=1)
    assert m.sum() == pytest.approx(8.0, rel=1e-14) and r.max() < 3.821
    ratio = m / prof.at(r)[0]
    np.testing.assert_allclose(ratio, ratio[0], rtol=1e-12)
    o = np.argsort(r)
    cm = np.cumsum(m[o]) / m.sum()
    for f, tol in ((0.5, 3e-3), (0.9, 1e-2), (0.99, 4e-3)):
        assert r[o][np.searchsorted(cm, f)] == pytest.approx(prof.radius_enclosing(f),
                                                             rel=tol), f
    # number density uniform: the ball's points, only scaled
    np.testing.assert_allclose(np.sort(r)[[1499, 2699]] / 3.821,
                               np.sort(np.linalg.norm(hcp_ball(3000), axis=1))[[1499, 2699]],
                               rtol=1e-12)


def test_relaxed_star_does_not_depend_on_the_runs_courant(scenes_dir):
    """The relaxation steps by star.relax_courant alone: stars relaxed under different
    sph.courant are the same to the bit and share one cache entry, while the keys that
    shape the relaxed star (gravity.theta, star.relax_courant) still part them."""
    import hybrid.stars.build as build
    from hybrid.scene import Scene
    from hybrid.units import get_units

    base = ["star.n_particles=200", "star.relax_time_tdyn=1"]
    a = Scene.from_toml(scenes_dir / "star.toml", base + ["sph.courant=0.3"])
    b = Scene.from_toml(scenes_dir / "star.toml", base + ["sph.courant=0.07"])
    prof = polytrope_profile(3.0, 8.0, 3.821)
    assert build._key(a, prof) == build._key(b, prof)
    for other in ("gravity.theta=0.3", "star.relax_courant=0.3"):
        assert build._key(a.with_overrides([other]), prof) != build._key(a, prof), other
    units = get_units(a.units.constants)
    ga, _, ia = build.build_star(a, units, use_cache=False, log=None)
    gb, _, ib = build.build_star(b, units, use_cache=False, log=None)
    assert ia["steps"] == ib["steps"] > 10
    for k in build.CACHED:
        assert getattr(ga, k).tobytes() == getattr(gb, k).tobytes(), k

"""EOS: ideal gas, and gas + radiation (thesis eq. 1.9): the quartic round trip, the
pressure itself, and Gamma_1 against the adiabat's own slope."""
import numpy as np
import pytest

from hybrid.sph.eos import (entropy_gas_radiation_np, ideal_eos, ideal_radiation_eos,
                            temperature_gas_radiation, u_gas_radiation, u_on_adiabat)
from hybrid.units import get_units

UNITS = get_units("iau")
K_MH, A_RAD = UNITS.temperature_factor(), UNITS.a_rad_code()


def _eos(rho, u, mu):
    n = rho.shape[0]
    p, cs, temp = np.empty(n), np.empty(n), np.empty(n)
    ideal_radiation_eos(rho, u, mu, K_MH, A_RAD, p, cs, temp)
    return p, cs, temp


def _rho_at_beta(beta, t, mu):
    """Density where P_gas / P = beta at temperature t: rho k T / mu = beta/(1-beta) a T^4/3."""
    return beta / (1.0 - beta) * A_RAD * t**3 * mu / (3.0 * K_MH)


def test_temperature_round_trip_over_the_whole_range():
    """u(rho, T) -> T to 1e-10 relative, rho 1e-12..1e3 g/cc, T 1e3..1e9 K."""
    rho_cgs, t_k = np.meshgrid(np.logspace(-12, 3, 61), np.logspace(3, 9, 61))
    rho = rho_cgs.ravel() / UNITS.density_g_per_cm3
    t_in = t_k.ravel()
    for mu in (0.6, 1.3):
        u = u_gas_radiation(rho, t_in, mu, K_MH, A_RAD)
        t_out = np.array([temperature_gas_radiation(r, e, mu, K_MH, A_RAD)
                          for r, e in zip(rho, u)])
        assert np.max(np.abs(t_out / t_in - 1)) < 1e-10


def test_pressure_is_gas_plus_radiation():
    """P = rho k T / (mu m_H) + a T^4 / 3 at the temperature u was made from, from
    gas-dominated to radiation-dominated (measured: agreement to 2e-16 relative)."""
    rho_cgs, t_k = np.meshgrid(np.logspace(-10, 2, 25), np.logspace(4, 8.5, 19))
    rho = rho_cgs.ravel() / UNITS.density_g_per_cm3
    t = t_k.ravel()
    mu = np.linspace(0.6, 1.3, rho.shape[0])
    p, _, temp = _eos(rho, u_gas_radiation(rho, t, mu, K_MH, A_RAD), mu)
    expected = rho * K_MH * t / mu + A_RAD * t**4 / 3.0
    np.testing.assert_allclose(temp, t, rtol=1e-12)
    np.testing.assert_allclose(p, expected, rtol=1e-12)
    beta = rho * K_MH * t / mu / expected
    assert beta.min() < 1e-3 and beta.max() > 0.999  # both limits covered


def test_gamma1_at_half_radiation_pressure():
    """beta = 1/2 (gamma = 5/3 gas): Gamma_1 = (32 - 12 - 3/4) / (24 - 21/2) = 1.425926."""
    t, mu = np.array([1e7]), np.array([0.62])
    rho = _rho_at_beta(0.5, t, mu)
    p, cs, _ = _eos(rho, u_gas_radiation(rho, t, mu, K_MH, A_RAD), mu)
    assert cs[0] ** 2 * rho[0] / p[0] == pytest.approx(1.4259259259, rel=1e-10)


@pytest.mark.parametrize("beta", [1e-4, 0.1, 0.5, 0.9, 1 - 1e-4])
def test_gamma1_is_the_slope_of_the_adiabat(beta):
    """c_s^2 rho / P = (d ln P / d ln rho) at fixed entropy, the adiabat taken from the
    entropy of gas + radiation (hybrid.sph.eos.u_on_adiabat), independent of the Gamma_1
    formula; central differences of 1e-4 in ln rho (measured agreement ~1e-9)."""
    t, mu = np.array([3e6]), np.array([0.7])
    rho = _rho_at_beta(beta, t, mu)
    s = entropy_gas_radiation_np(rho, t, mu, K_MH, A_RAD)
    eps = 1e-4
    rho3 = rho[0] * np.exp(np.array([-eps, 0.0, eps]))
    u3 = np.empty(3)
    u_on_adiabat(rho3, np.full(3, s[0]), np.full(3, mu[0]), K_MH, A_RAD, u3)
    p3, cs3, _ = _eos(rho3, u3, np.full(3, mu[0]))
    slope = (np.log(p3[2]) - np.log(p3[0])) / (2 * eps)
    assert cs3[1] ** 2 * rho3[1] / p3[1] == pytest.approx(slope, rel=1e-7)


def test_gas_radiation_limits():
    rho = np.array([1.0, 1e-12]) / UNITS.density_g_per_cm3  # gas-, radiation-dominated
    t = np.array([1e4, 1e9])
    mu = np.full(2, 0.62)
    p, cs, temp = _eos(rho, u_gas_radiation(rho, t, mu, K_MH, A_RAD), mu)
    assert temp == pytest.approx(t, rel=1e-12)
    # Gamma_1 -> 5/3 for gas, 4/3 for radiation
    assert cs[0] ** 2 * rho[0] / p[0] == pytest.approx(5 / 3, rel=1e-6)
    assert cs[1] ** 2 * rho[1] / p[1] == pytest.approx(4 / 3, rel=1e-3)


def test_ideal_gas():
    rho, u = np.array([1.0, 0.125]), np.array([1.5, 1.2])
    p, cs = np.empty(2), np.empty(2)
    ideal_eos(rho, u, 5 / 3, p, cs)
    assert p == pytest.approx([1.0, 0.1])
    assert cs == pytest.approx(np.sqrt(5 / 3 * p / rho))

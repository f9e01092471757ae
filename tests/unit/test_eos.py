"""EOS: ideal gas, and the gas + radiation quartic round trip (thesis eq. 1.9)."""
import numpy as np
import pytest

from hybrid.sph.eos import (ideal_eos, ideal_radiation_eos, temperature_gas_radiation,
                            u_gas_radiation)
from hybrid.units import get_units


def test_temperature_round_trip_over_the_whole_range():
    """u(rho, T) -> T to 1e-10 relative, rho 1e-12..1e3 g/cc, T 1e3..1e9 K."""
    un = get_units("iau")
    k_mh, a = un.temperature_factor(), un.a_rad_code()
    rho_cgs, t_k = np.meshgrid(np.logspace(-12, 3, 61), np.logspace(3, 9, 61))
    rho = rho_cgs.ravel() / un.density_g_per_cm3
    t_in = t_k.ravel()
    for mu in (0.6, 1.3):
        u = u_gas_radiation(rho, t_in, mu, k_mh, a)
        t_out = np.array([temperature_gas_radiation(r, e, mu, k_mh, a) for r, e in zip(rho, u)])
        assert np.max(np.abs(t_out / t_in - 1)) < 1e-10


def test_gas_radiation_limits():
    un = get_units("iau")
    k_mh, a = un.temperature_factor(), un.a_rad_code()
    n = 2
    rho = np.array([1.0, 1e-12]) / un.density_g_per_cm3  # gas-dominated, radiation-dominated
    t = np.array([1e4, 1e9])
    mu = np.full(n, 0.62)
    u = u_gas_radiation(rho, t, mu, k_mh, a)
    p, cs, temp = np.empty(n), np.empty(n), np.empty(n)
    ideal_radiation_eos(rho, u, mu, k_mh, a, p, cs, temp)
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

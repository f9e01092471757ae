"""Sedov-Taylor similarity solution: xi0 and energy of the profile."""
import numpy as np
import pytest

from hybrid.analytic.sedov import sedov_profile, sedov_radius, sedov_xi0


@pytest.mark.parametrize("gamma, xi0", [(5 / 3, 1.1517), (1.4, 1.0328)])
def test_xi0(gamma, xi0):
    assert sedov_xi0(gamma) == pytest.approx(xi0, abs=1e-4)


@pytest.mark.parametrize("gamma", [5 / 3, 1.4])
def test_profile_carries_the_blast_energy(gamma):
    t, e = 0.1, 2.0
    big_r = sedov_radius(t, e, 1.0, gamma)
    r = np.linspace(0, big_r * (1 - 1e-9), 20001)
    rho, u, p = sedov_profile(r, t, e, 1.0, gamma)
    energy = np.trapezoid(4 * np.pi * r**2 * (0.5 * rho * u**2 + p / (gamma - 1)), r)
    assert energy == pytest.approx(e, rel=2e-3)
    # strong-shock jump just behind the front
    assert rho[-1] == pytest.approx((gamma + 1) / (gamma - 1), rel=1e-3)

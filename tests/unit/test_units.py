"""hybrid.units: code units for both constant sets (thesis eq. 2.1 and sec. 2.2 figures)."""
import math

import pytest

from hybrid.units import get_units


def test_starsmasher_units_match_thesis_eq_2_1():
    u = get_units("starsmasher")
    assert u.time_s == pytest.approx(1593.6, abs=0.05)
    assert u.energy_erg == pytest.approx(3.79e48, rel=2e-3)
    assert u.luminosity_erg_per_s == pytest.approx(2.38e45, rel=2e-3)


def test_iau_units_close_to_starsmasher():
    iau, ss = get_units("iau"), get_units("starsmasher")
    assert iau.time_s == pytest.approx(ss.time_s, rel=1e-3)
    assert iau.rsun_cm == 6.957e10  # IAU 2015 nominal solar radius


@pytest.mark.parametrize("constants, edot", [("starsmasher", 3.961e-6), ("iau", 3.959e-6)])
def test_feedback_luminosity_at_eddington_alpha_100(constants, edot):
    """Edot_fb = eps_r eps_f Mdot_Edd c^2 with alpha_E = 100, M = 15 Msun (thesis Table 4.1)."""
    u = get_units(constants)
    m_bh = 15 * u.msun_g
    mdot_edd = 4 * math.pi * 100 * u.G_cgs * m_bh * u.m_p_g / (0.1 * u.sigma_T_cm2
                                                                * u.c_cm_per_s)
    l_fb = 0.1 * 0.05 * mdot_edd * u.c_cm_per_s**2
    assert l_fb / u.luminosity_erg_per_s == pytest.approx(edot, abs=1.5e-9)
    # alpha_E = 1 Eddington rate, thesis eq. 2.13a
    assert mdot_edd / 100 == pytest.approx(2.10e19, rel=3e-3)


def test_derived_units_are_consistent():
    u = get_units("iau")
    assert u.velocity_cm_per_s == pytest.approx(u.rsun_cm / u.time_s)
    assert u.pressure_dyn_per_cm2 == pytest.approx(u.density_g_per_cm3
                                                   * u.velocity_cm_per_s**2)
    assert u.specific_energy_erg_per_g == pytest.approx(u.velocity_cm_per_s**2)
    assert u.c_code == pytest.approx(u.c_cm_per_s * u.time_s / u.rsun_cm)


def test_unknown_constant_set():
    with pytest.raises(ValueError, match="units.constants"):
        get_units("cgs")

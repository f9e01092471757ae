"""Code units and conversions.

Inside `hybrid` every quantity is in code units: G = 1, mass in solar masses, length in solar
radii, so that the time unit is t_unit = sqrt(Rsun^3 / (G Msun)) (thesis eq. 2.1, ~1593 s).
Everything else is derived from these three (energy E_unit = G Msun^2 / Rsun, luminosity
L_unit = E_unit / t_unit, ...).

Two constant sets are offered:

* ``"iau"``: IAU 2015 nominal solar values and CODATA constants, taken from astropy;
* ``"starsmasher"``: the constants hard-wired in StarSmasher (G = 6.67390e-8 cgs,
  Msun = 1.9891e33 g, Rsun = 6.9599e10 cm), which the thesis figures use.

astropy is imported only here (and at the API edges); the rest of the code sees plain floats.
Quantities in other units carry the unit in their name (``time_s``, ``energy_erg``...).
"""
from __future__ import annotations

from dataclasses import dataclass
from functools import lru_cache
import math

__all__ = ["UnitSystem", "get_units", "CONSTANT_SETS"]

CONSTANT_SETS = ("iau", "starsmasher")


@dataclass(frozen=True)
class UnitSystem:
    """A set of physical constants (cgs) and the code units they define.

    Attributes ending in ``_cgs`` or carrying a unit in the name are in that unit; the
    derived ``*_unit_*`` properties give one code unit of the quantity in cgs.
    """

    name: str
    G_cgs: float            # gravitational constant [cm^3 g^-1 s^-2]
    msun_g: float           # mass unit [g]
    rsun_cm: float          # length unit [cm]
    c_cm_per_s: float       # speed of light
    m_p_g: float            # proton mass
    m_H_g: float            # hydrogen-atom mass (mean molecular weight unit in eq. 1.9)
    k_B_erg_per_K: float    # Boltzmann constant
    a_rad_cgs: float        # radiation constant [erg cm^-3 K^-4]
    sigma_T_cm2: float      # Thomson cross-section

    # -- derived code units (one code unit expressed in cgs) ---------------------------------
    @property
    def time_s(self) -> float:
        """t_unit = sqrt(Rsun^3 / (G Msun)) [s] (thesis eq. 2.1)."""
        return math.sqrt(self.rsun_cm**3 / (self.G_cgs * self.msun_g))

    @property
    def velocity_cm_per_s(self) -> float:
        return self.rsun_cm / self.time_s

    @property
    def energy_erg(self) -> float:
        """E_unit = G Msun^2 / Rsun [erg]."""
        return self.G_cgs * self.msun_g**2 / self.rsun_cm

    @property
    def luminosity_erg_per_s(self) -> float:
        """L_unit = E_unit / t_unit [erg/s]."""
        return self.energy_erg / self.time_s

    @property
    def density_g_per_cm3(self) -> float:
        return self.msun_g / self.rsun_cm**3

    @property
    def pressure_dyn_per_cm2(self) -> float:
        return self.energy_erg / self.rsun_cm**3

    @property
    def specific_energy_erg_per_g(self) -> float:
        return self.energy_erg / self.msun_g

    @property
    def mass_rate_g_per_s(self) -> float:
        return self.msun_g / self.time_s

    @property
    def acceleration_cm_per_s2(self) -> float:
        return self.rsun_cm / self.time_s**2

    # -- physical constants in code units -----------------------------------------------------
    @property
    def c_code(self) -> float:
        """Speed of light in code velocity units."""
        return self.c_cm_per_s / self.velocity_cm_per_s

    def temperature_factor(self) -> float:
        """k_B / m_H in code specific-energy units per kelvin (u = 3/2 kT/(mu m_H))."""
        return self.k_B_erg_per_K / self.m_H_g / self.specific_energy_erg_per_g

    def a_rad_code(self) -> float:
        """Radiation constant in code energy density per K^4."""
        return self.a_rad_cgs / self.pressure_dyn_per_cm2

    def as_dict(self) -> dict[str, float]:
        """Unit conversion factors, for snapshot headers and run metadata."""
        return {
            "UnitLength_in_cm": self.rsun_cm,
            "UnitMass_in_g": self.msun_g,
            "UnitVelocity_in_cm_per_s": self.velocity_cm_per_s,
            "UnitTime_in_s": self.time_s,
            "UnitEnergy_in_erg": self.energy_erg,
            "GravityConstant_in_cgs": self.G_cgs,
        }


def _iau() -> UnitSystem:
    from astropy import constants as const

    return UnitSystem(
        name="iau",
        G_cgs=const.G.cgs.value,
        # IAU 2015 nominal values are defined through GM_sun; M_sun = GM_sun / G keeps
        # G * Msun exact, which is what the time unit depends on.
        msun_g=const.M_sun.cgs.value,
        rsun_cm=const.R_sun.cgs.value,
        c_cm_per_s=const.c.cgs.value,
        m_p_g=const.m_p.cgs.value,
        m_H_g=1.00784 * const.u.cgs.value,
        k_B_erg_per_K=const.k_B.cgs.value,
        a_rad_cgs=(4.0 * const.sigma_sb / const.c).cgs.value,
        sigma_T_cm2=const.sigma_T.cgs.value,
    )


def _starsmasher() -> UnitSystem:
    # StarSmasher starsmasher.h / the thesis appendix (balAV3.f: m_proton, sigmaT).
    return UnitSystem(
        name="starsmasher",
        G_cgs=6.67390e-8,
        msun_g=1.9891e33,
        rsun_cm=6.9599e10,
        c_cm_per_s=2.99792458e10,
        m_p_g=1.6726219e-24,
        m_H_g=1.6726219e-24,
        k_B_erg_per_K=1.380658e-16,
        a_rad_cgs=7.5646e-15,
        sigma_T_cm2=6.6524e-25,
    )


@lru_cache(maxsize=None)
def get_units(constants: str = "iau") -> UnitSystem:
    """Return the unit system for a constant set name ("iau" or "starsmasher")."""
    if constants == "iau":
        return _iau()
    if constants == "starsmasher":
        return _starsmasher()
    raise ValueError(f"units.constants = {constants!r}: must be one of {CONSTANT_SETS}")

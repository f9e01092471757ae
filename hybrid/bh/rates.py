"""The gas state at the BH and its accretion and feedback rates (Seitanakis 2019, sec.
2.2-2.3, eqs. 2.14-2.16; where the text is silent, the appendix's balAV3.f, the code that
made the thesis's figures).

Gas state at the BH, over the particles j whose own kernel contains it (d_j = |x_j - x_BH|
< 2 h_j; balAV3.f: ``dist_to_BH2 .lt. 4*hp(j)**2``), w_j = W(d_j, h_j):

    rho_BH = sum_j m_j w_j,
    v_gas  = sum_j m_j w_j v_j / rho_BH,          v_rel = v_gas - v_BH,
    c_s^2  = gamma sum_j m_j w_j (P_j / rho_j) / rho_BH,

with gamma = 5/3 fixed, as balAV3.f has it (the text's eq. 2.14a leaves c_s open);
``accretion.sound_speed = "eos"`` takes the EOS's own c_s^2 = Gamma_1 P / rho of each
particle instead (the same for an ideal gas of gamma 5/3, smaller where radiation matters).
No kernel contains the BH: every rate is zero (balAV3.f's ``rhoBH .gt. 0`` branch).

Rates (G = 1 in code units):

    Mdot_B   = 4 pi alpha G^2 M^2 rho_BH / (c_s^2 + v_rel^2)^(3/2)      (2.14a), alpha = 100
    Mdot_Edd = 4 pi alpha_E G M m_p / (eps_r sigma_T c)                 (2.14b)
    Mdot_BH  = min(Mdot_B, Mdot_Edd)                                    (2.15)
    Edot_fb  = eps_r eps_f Mdot_BH c^2                                  (2.16)

m_p, sigma_T and c come from the unit system (hybrid.units): the thesis's own values with
``units.constants = "starsmasher"``, astropy's with ``"iau"``. balAV3.f reports
Mdot_Edd = 0 while no kernel contains the BH (its print-out needs a value); here mdot_edd is
the Eddington rate of the BH at every row, a property of the BH alone (thesis sec. 2.2:
"constant").
"""
from __future__ import annotations

import math
from dataclasses import dataclass

import numba as nb
import numpy as np

from hybrid.kernels import kernel_w

__all__ = ["GasAtBH", "gas_at_bh", "distances2", "bondi_hoyle_rate", "eddington_rate",
           "feedback_luminosity", "SOUND_SPEEDS"]

#: accretion.sound_speed: "thesis" (5/3 <P/rho>, balAV3.f) or "eos" (<Gamma_1 P/rho>)
SOUND_SPEEDS = ("thesis", "eos")
_GAMMA_THESIS = 5.0 / 3.0


@nb.njit(cache=True)
def _distances2(pos, x_bh, d2):
    for i in range(pos.shape[0]):
        dx = pos[i, 0] - x_bh[0]
        dy = pos[i, 1] - x_bh[1]
        dz = pos[i, 2] - x_bh[2]
        d2[i] = dx * dx + dy * dy + dz * dz


def distances2(pos: np.ndarray, x_bh: np.ndarray, out: np.ndarray | None = None) -> np.ndarray:
    """|x_i - x_BH|^2 of every gas particle. Serial, as are the models' weights: an O(N)
    pass of a few ns per particle (~0.05 ms at N = 1e4) costs less than waking the threads
    (a parallel launch took ~8 ms while another job held the cores, measured 2026-12-17)."""
    out = np.empty(pos.shape[0]) if out is None else out
    _distances2(pos, np.ascontiguousarray(x_bh, dtype=np.float64), out)
    return out


@nb.njit(cache=True)
def _gas_sums(d2, vel, mass, h, c2, kid):
    # serial: the sums' order is fixed, so the rates do not depend on the thread count;
    # one pass over N positions costs ~N ns, far below a force pass
    rho = vx = vy = vz = cs = 0.0
    n = 0
    for j in range(d2.shape[0]):
        hj = h[j]
        if d2[j] < 4.0 * hj * hj:
            mw = mass[j] * kernel_w(math.sqrt(d2[j]), hj, kid)
            rho += mw
            vx += mw * vel[j, 0]
            vy += mw * vel[j, 1]
            vz += mw * vel[j, 2]
            cs += mw * c2[j]
            n += 1
    return rho, vx, vy, vz, cs, n


@dataclass(frozen=True)
class GasAtBH:
    """The gas state at the BH: density, sound speed squared and relative velocity squared
    (code units), and the number of particles whose kernel contains it."""

    rho: float = 0.0
    cs2: float = 0.0
    vrel2: float = 0.0
    n_kernels: int = 0


def gas_at_bh(d2, vel, mass, h, pressure, rho, cs, v_bh, kid: int,
              sound_speed: str = "thesis") -> GasAtBH:
    """The kernel-weighted gas state at the BH (module docstring). ``d2``: squared distances
    to the BH (``distances2``); ``pressure``, ``rho``, ``cs``: each particle's P, rho and EOS
    sound speed from the last density pass; ``v_bh`` the BH's velocity."""
    if sound_speed == "thesis":
        c2 = _GAMMA_THESIS * pressure / rho
    elif sound_speed == "eos":
        c2 = cs * cs
    else:
        raise ValueError(f"accretion.sound_speed = {sound_speed!r}: must be one of "
                         f"{SOUND_SPEEDS}")
    s_rho, vx, vy, vz, s_c2, n = _gas_sums(d2, vel, mass, h, c2, kid)
    if not s_rho > 0.0:
        return GasAtBH()
    v = np.array([vx, vy, vz]) / s_rho - np.asarray(v_bh, dtype=np.float64)
    return GasAtBH(rho=s_rho, cs2=s_c2 / s_rho, vrel2=float(v @ v), n_kernels=n)


def bondi_hoyle_rate(m_bh: float, gas: GasAtBH, alpha: float) -> float:
    """Mdot_B = 4 pi alpha G^2 M^2 rho / (c_s^2 + v_rel^2)^(3/2) [Msun / t_unit]
    (thesis eq. 2.14a, G = 1; zero when no kernel contains the BH)."""
    if gas.rho <= 0.0:
        return 0.0
    return 4.0 * math.pi * alpha * m_bh * m_bh * gas.rho / (gas.cs2 + gas.vrel2) ** 1.5


def eddington_rate(m_bh: float, alpha_edd: float, eps_r: float, units) -> float:
    """Mdot_Edd = 4 pi alpha_E G M m_p / (eps_r sigma_T c) [Msun / t_unit] (thesis eq.
    2.14b), evaluated in cgs with the unit system's constants and converted."""
    g_per_s = (4.0 * math.pi * alpha_edd * units.G_cgs * m_bh * units.msun_g * units.m_p_g
               / (eps_r * units.sigma_T_cm2 * units.c_cm_per_s))
    return g_per_s / units.mass_rate_g_per_s


def feedback_luminosity(mdot_bh: float, eps_r: float, eps_f: float, units) -> float:
    """Edot_fb = eps_r eps_f Mdot_BH c^2 [L_unit] (thesis eq. 2.16)."""
    return eps_r * eps_f * mdot_bh * units.c_code ** 2

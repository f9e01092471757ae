"""A stellar core as a softened point mass, and the gas envelope in equilibrium with it.

The dense centre of the profile is replaced by a point mass M_c (star.core_mass) that acts on
the gas through the kernel-softened potential of hybrid.gravity.point_mass (softening eps =
star.core_softening: Newtonian beyond 2 eps). Following Phantom's softened-core stars (Lau et
al. 2022, ApJS 263, 35, sec. 2.2), the profile is kept as it is outside a radius r_c and the
gas inside r_c is rebuilt as an isentropic polytrope,

    P = P(r_c) (rho / rho(r_c))^Gamma,   Gamma = 5/3,

in hydrostatic equilibrium with itself and the softened core,

    dP/dr = -rho G [m_gas(r) + M_c f(r / 2 eps)] / r^2,    dm_gas/dr = 4 pi r^2 rho,

(f the softened enclosed-mass fraction of hybrid.kernels), integrated inwards from
r_c with m_gas(r_c) = m(r_c) - M_c. r_c is found (by bisection) so that m_gas -> 0 at the
centre. Outside r_c the gas plus the core have the profile's mass, so the envelope keeps its
equilibrium; the core's kernel must fit inside r_c (2 eps <= r_c). The inner gas has constant
entropy (convectively neutral for an ideal gas, stable where radiation lowers Gamma_1), so
the relaxation can hold each particle on its adiabat. The shortest gas timesteps go with the
densest gas, which the core replaces.
"""
from __future__ import annotations

import math

import numpy as np
from scipy.integrate import solve_ivp
from scipy.optimize import brentq

from hybrid.kernels import force_factor
from hybrid.scene import SceneError
from hybrid.stars.profiles import Profile

__all__ = ["core_envelope"]

GAMMA_INNER = 5.0 / 3.0
_N_INNER = 400


def _inner(profile: Profile, core_mass: float, eps: float, kid: int, r_c: float,
           dense: bool = False):
    """Integrate the inner polytrope inwards from r_c; returns (m_gas at the centre, or
    minus the radius where the gas ran out) and, with dense=True, the solution."""
    rho_c = float(np.interp(r_c, profile.r, profile.rho))
    p_c = float(np.interp(r_c, profile.r, profile.pressure))
    m_c = float(np.interp(r_c, profile.r, profile.m)) - core_mass
    if m_c <= 0.0:
        return -r_c, None

    def rhs(r, y):
        p, m = y
        rho = rho_c * (max(p, 0.0) / p_c) ** (1.0 / GAMMA_INNER)
        # softened core: a = M_c F(r, eps) r with F = f / r^3 inside 2 eps
        g = m / (r * r) + core_mass * force_factor(r, eps, kid) * r
        return [-rho * g, 4.0 * math.pi * r * r * rho]

    def empty(r, y):
        return y[1]

    empty.terminal = True
    r_end = 1e-6 * r_c
    sol = solve_ivp(rhs, (r_c, r_end), [p_c, m_c], events=empty, rtol=1e-10, atol=1e-14,
                    dense_output=dense)
    if sol.t_events[0].size:
        return -float(sol.t_events[0][0]), sol
    return float(sol.y[1, -1]), sol


def core_envelope(profile: Profile, core_mass: float, eps: float, kid: int) -> Profile:
    """The gas part of ``profile`` around a softened core of mass core_mass (module doc)."""
    if core_mass <= 0.0:
        return profile
    r_lo = float(np.interp(core_mass, profile.m, profile.r)) * (1 + 1e-9)
    r_hi = 0.95 * profile.radius
    f_lo = _inner(profile, core_mass, eps, kid, r_lo)[0]
    f_hi = _inner(profile, core_mass, eps, kid, r_hi)[0]
    if not (f_lo < 0.0 < f_hi):
        raise SceneError("star.core_mass", f"got {core_mass:g}: no isentropic envelope "
                         "around a core of this mass fits inside the star")
    r_c = brentq(lambda r: _inner(profile, core_mass, eps, kid, r)[0], r_lo, r_hi,
                 xtol=1e-10 * profile.radius)
    if 2.0 * eps > r_c:
        raise SceneError("star.core_softening", f"got {eps:g}: the core's kernel (2 x "
                         f"softening) must fit inside the rebuilt centre, r_c = {r_c:.4g} Rsun "
                         f"for core_mass = {core_mass:g}; lower it or raise star.core_mass")
    _, sol = _inner(profile, core_mass, eps, kid, r_c, dense=True)
    r_in = np.linspace(0.0, r_c, _N_INNER, endpoint=False)
    y = sol.sol(np.maximum(r_in, sol.t[-1]))
    p_in = y[0]
    m_in = np.maximum(y[1], 0.0)
    m_in[0] = 0.0
    rho_c = float(np.interp(r_c, profile.r, profile.rho))
    p_c = float(np.interp(r_c, profile.r, profile.pressure))
    rho_in = rho_c * (p_in / p_c) ** (1.0 / GAMMA_INNER)
    out = profile.r >= r_c
    r = np.concatenate([r_in, profile.r[out]])
    m = np.concatenate([np.maximum.accumulate(m_in), profile.m[out] - core_mass])
    rho = np.concatenate([rho_in, profile.rho[out]])
    p = np.concatenate([p_in, profile.pressure[out]])
    mu = np.interp(r, profile.r, profile.mu)
    return Profile(r=r, m=m, rho=rho, pressure=p, mu=mu,
                   source=f"{profile.source} with a {core_mass:g} Msun core (softening "
                          f"{eps:g} Rsun, isentropic inside {r_c:.4g} Rsun)")

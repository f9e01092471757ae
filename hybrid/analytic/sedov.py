"""Sedov-Taylor point explosion in a uniform medium (Sedov 1959; Landau & Lifshitz, Fluid
Mechanics, sec. 106), spherical, strong shock, ideal gas.

The shock radius is R(t) = xi0 (E t^2 / rho0)^(1/5). Behind it the flow is self-similar in
xi = r / R: with the shock speed D = dR/dt = 2R / (5t),

    u = D f(xi),   rho = rho0 g(xi),   p = rho0 D^2 k(xi).

Substituting into the Euler equations (D ~ R^(-3/2), so dD/dt = -3/2 D^2 / R) gives, with
w = f - xi,

    g f' + w g'                = -2 f g / xi           (mass)
    w f' + k' / g              =  3/2 f                (momentum)
    w k' - gamma k w g' / g    =  3 k                  (entropy p rho^-gamma conserved on flow lines)

integrated inwards from the strong-shock jump conditions f = k = 2/(gamma+1),
g = (gamma+1)/(gamma-1) at xi = 1. Energy conservation fixes xi0:
E = 4 pi rho0 D^2 R^3 I with I = int_0^1 xi^2 (g f^2 / 2 + k / (gamma-1)) dxi, so
xi0 = (16 pi I / 25)^(-1/5) (1.1517 for gamma = 5/3, 1.0328 for gamma = 1.4).
"""
from __future__ import annotations

import math
from functools import lru_cache

import numpy as np
from scipy.integrate import solve_ivp

__all__ = ["sedov_xi0", "sedov_radius", "sedov_profile"]

_XI_MIN = 1e-3


def _rhs(xi, y, gamma):
    f, g, k = y
    w = f - xi
    a = np.array([[g, w, 0.0],
                  [w, 0.0, 1.0 / g],
                  [0.0, -gamma * k * w / g, w]])
    b = np.array([-2.0 * f * g / xi, 1.5 * f, 3.0 * k])
    return np.linalg.solve(a, b)


@lru_cache(maxsize=16)
def _solution(gamma: float):
    y1 = [2.0 / (gamma + 1), (gamma + 1) / (gamma - 1), 2.0 / (gamma + 1)]
    sol = solve_ivp(_rhs, (1.0, _XI_MIN), y1, args=(gamma,), method="LSODA", rtol=1e-10,
                    atol=1e-14, dense_output=True)
    if not sol.success:  # pragma: no cover - the ODE is regular on (0, 1]
        raise RuntimeError(f"Sedov similarity integration failed: {sol.message}")
    xi = np.geomspace(_XI_MIN, 1.0, 4001)
    f, g, k = sol.sol(xi)
    integrand = xi**2 * (0.5 * g * f**2 + k / (gamma - 1))
    # trapezoid on the geometric grid, plus the nearly uniform-pressure core below _XI_MIN
    integral = np.trapezoid(integrand, xi) + k[0] / (gamma - 1) * _XI_MIN**3 / 3.0
    xi0 = (16.0 * math.pi * integral / 25.0) ** -0.2
    return sol, xi0


def sedov_xi0(gamma: float) -> float:
    """The dimensionless constant xi0 of R = xi0 (E t^2 / rho0)^(1/5)."""
    return _solution(float(gamma))[1]


def sedov_radius(t: float, energy: float = 1.0, rho0: float = 1.0, gamma: float = 5 / 3):
    """Shock radius R(t) = xi0 (E t^2 / rho0)^(1/5)."""
    return sedov_xi0(gamma) * (energy * t * t / rho0) ** 0.2


def sedov_profile(r, t: float, energy: float = 1.0, rho0: float = 1.0, gamma: float = 5 / 3):
    """(rho, u_radial, p) at radii r (array) and time t; the undisturbed medium (rho0, 0,
    p = 0, the strong-shock limit) outside the shock, and the xi < 1e-3 core held at its
    xi = 1e-3 pressure with density and velocity going to zero."""
    sol, xi0 = _solution(float(gamma))
    r = np.asarray(r, dtype=float)
    big_r = xi0 * (energy * t * t / rho0) ** 0.2
    d = 0.4 * big_r / t
    xi = r / big_r
    rho = np.full_like(r, rho0)
    u = np.zeros_like(r)
    p = np.zeros_like(r)
    inside = xi < 1.0
    xc = np.clip(xi[inside], _XI_MIN, 1.0)
    f, g, k = sol.sol(xc)
    core = xi[inside] < _XI_MIN
    f = np.where(core, f * xi[inside] / _XI_MIN, f)
    g = np.where(core, 0.0, g)
    rho[inside] = rho0 * g
    u[inside] = d * f
    p[inside] = rho0 * d * d * k
    return rho, u, p

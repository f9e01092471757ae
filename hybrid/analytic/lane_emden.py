"""Lane-Emden equation for polytropes P = K rho^(1 + 1/n) (Chandrasekhar 1939, ch. IV).

    (1/xi^2) d/dxi (xi^2 dtheta/dxi) = -theta^n,  theta(0) = 1, theta'(0) = 0,

rho = rho_c theta^n, r = alpha xi. Integrated with scipy from a series start
theta = 1 - xi^2/6 + n xi^4/120 to the first zero xi_1 (theta(xi_1) = 0, found as an event).
For n = 5 the polytrope has infinite radius and is refused.
"""
from __future__ import annotations

from functools import lru_cache

import numpy as np
from scipy.integrate import solve_ivp

__all__ = ["lane_emden", "XI_MAX"]

# the integration's end: a polytrope whose surface lies beyond is refused
XI_MAX = 1e4


@lru_cache(maxsize=32)
def _solve(n: float, n_points: int):
    if not 0.0 <= n < 5.0:
        raise ValueError(f"polytropic index n = {n!r}: must be in [0, 5)")
    xi0 = 1e-4
    y0 = [1 - xi0**2 / 6 + n * xi0**4 / 120, -xi0 / 3 + n * xi0**3 / 30]

    def rhs(xi, y):
        th = max(y[0], 0.0)
        return [y[1], -th**n - 2.0 * y[1] / xi]

    def surface(xi, y):
        return y[0]

    surface.terminal = True
    surface.direction = -1
    # xi_1 grows without bound as n -> 5 (31.8 at n = 4.5, ~170 at 4.9)
    sol = solve_ivp(rhs, (xi0, XI_MAX), y0, events=surface, dense_output=True, rtol=1e-11,
                    atol=1e-13, method="DOP853")
    if not len(sol.t_events[0]):
        raise ValueError(f"polytropic index n = {n!r}: the Lane-Emden solution reaches no "
                         f"surface within xi = {XI_MAX:g} (the radius is infinite at n = 5)")
    xi1 = float(sol.t_events[0][0])
    xi = np.concatenate([[0.0], np.geomspace(xi0, xi1, n_points - 1)])
    th, dth = sol.sol(np.clip(xi, xi0, xi1))
    th[0], dth[0] = 1.0, 0.0
    th[-1] = 0.0
    return xi, np.maximum(th, 0.0), dth, xi1


def lane_emden(n: float, n_points: int = 2000):
    """(xi, theta, dtheta/dxi, xi_1) for index n on a grid from 0 to the surface xi_1.

    xi_1 = 3.65375 (n = 1.5), 6.89685 (n = 3); -xi_1^2 theta'(xi_1) = 2.71406, 2.01824.
    """
    xi, th, dth, xi1 = _solve(float(n), int(n_points))
    return xi.copy(), th.copy(), dth.copy(), xi1

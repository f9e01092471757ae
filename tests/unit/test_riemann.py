"""hybrid.analytic.riemann against Toro (2009), Riemann Solvers and Numerical Methods for
Fluid Dynamics, 3rd ed., Tables 4.2 and 4.3 (gamma = 1.4), each value to the digits the
table gives (tolerance: half a unit of its last digit)."""
import math

import numpy as np
import pytest

from hybrid.analytic.riemann import riemann_exact, star_state

GAMMA = 1.4
# (left (rho, u, p), right (rho, u, p)), (p*, u*, rho*_L, rho*_R) as printed by Toro
TORO = [
    (((1.0, 0.0, 1.0), (0.125, 0.0, 0.1)), ("0.30313", "0.92745", "0.42632", "0.26557")),
    (((1.0, -2.0, 0.4), (1.0, 2.0, 0.4)), ("0.00189", "0.00000", "0.02185", "0.02185")),
    (((1.0, 0.0, 1000.0), (1.0, 0.0, 0.01)), ("460.894", "19.5975", "0.57506", "5.99924")),
    (((1.0, 0.0, 0.01), (1.0, 0.0, 100.0)), ("46.0950", "-6.19633", "5.99242", "0.57511")),
]


def _close(value, printed):
    decimals = len(printed.split(".")[1])
    return abs(value - float(printed)) <= 0.5 * 10.0**-decimals


@pytest.mark.parametrize("states, table", TORO, ids=["sod", "123", "left-blast", "right-blast"])
def test_star_region_matches_toro(states, table):
    left, right = states
    p, u = star_state(left, right, GAMMA)
    assert _close(p, table[0]), (p, table[0])
    assert _close(u, table[1]), (u, table[1])
    # the star-region densities, sampled just left and right of the contact at t = 1
    rho, vel, pres = riemann_exact(np.array([u - 1e-9, u + 1e-9]), 1.0, left, right, GAMMA)
    assert _close(rho[0], table[2]) and _close(rho[1], table[3]), (rho, table[2:])
    np.testing.assert_allclose(vel, u, rtol=1e-12, atol=1e-12)
    np.testing.assert_allclose(pres, p, rtol=1e-12)


def test_sod_wave_positions():
    """Sod at t = 0.2: the rarefaction from -c_L t to (u* - c*_L) t, the contact at u* t,
    the shock at S t with S = u_R + c_R sqrt((g+1)/(2g) p*/p_R + (g-1)/(2g)) (Toro eq.
    4.59); between them the constant states of the table."""
    left, right = (1.0, 0.0, 1.0), (0.125, 0.0, 0.1)
    t = 0.2
    p_star, u_star = star_state(left, right, GAMMA)
    c_l, c_r = math.sqrt(GAMMA), math.sqrt(GAMMA * 0.1 / 0.125)
    shock = c_r * math.sqrt((GAMMA + 1) / (2 * GAMMA) * p_star / 0.1 + (GAMMA - 1) / (2 * GAMMA))
    assert shock == pytest.approx(1.75216, abs=5e-6)  # Toro sec. 4.3.3
    rho_l_star = 1.0 * (p_star / 1.0) ** (1 / GAMMA)
    tail = u_star - c_l * (p_star / 1.0) ** ((GAMMA - 1) / (2 * GAMMA))
    x = np.array([-c_l * t - 1e-6, tail * t + 1e-6, u_star * t - 1e-6, u_star * t + 1e-6,
                  shock * t - 1e-6, shock * t + 1e-6])
    rho, vel, _ = riemann_exact(x, t, left, right, GAMMA)
    np.testing.assert_allclose(rho[[0, -1]], [1.0, 0.125])
    np.testing.assert_allclose(vel[[0, -1]], [0.0, 0.0])
    assert rho[1] == pytest.approx(rho_l_star, rel=1e-5)  # the fan's tail meets rho*_L
    assert _close(rho[2], "0.42632") and _close(rho[3], "0.26557")
    assert _close(rho[4], "0.26557")
    # inside the fan: the left Riemann invariant u + 2 c / (g - 1) is that of the left
    # state, each point lies on its characteristic x / t = u - c, and the flow is isentropic
    fan = np.linspace(-c_l * t, tail * t, 50)[1:-1]
    r_fan, u_fan, p_fan = riemann_exact(fan, t, left, right, GAMMA)
    c_fan = np.sqrt(GAMMA * p_fan / r_fan)
    np.testing.assert_allclose(u_fan + 2 * c_fan / (GAMMA - 1), 2 * c_l / (GAMMA - 1),
                               rtol=1e-12)
    np.testing.assert_allclose(u_fan - c_fan, fan / t, rtol=1e-12, atol=1e-12)
    np.testing.assert_allclose(p_fan / r_fan**GAMMA, 1.0, rtol=1e-12)

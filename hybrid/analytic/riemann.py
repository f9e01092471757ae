"""Exact solution of the Riemann problem for an ideal gas (Toro 2009, ch. 4).

The star-region pressure solves f_L(p) + f_R(p) + (u_R - u_L) = 0 (Toro eq. 4.5) by Newton
iteration from the two-rarefaction guess (eq. 4.46); the solution is then sampled at
xi = (x - x0) / t (sec. 4.5).
"""
from __future__ import annotations

import math

import numpy as np

__all__ = ["riemann_exact", "star_state"]


def _f(p, rho, pk, ck, g):
    if p > pk:  # shock (Toro eqs. 4.21, 4.37)
        a, b = 2.0 / ((g + 1) * rho), (g - 1) / (g + 1) * pk
        s = math.sqrt(a / (p + b))
        return (p - pk) * s, s * (1 - 0.5 * (p - pk) / (p + b))
    # rarefaction (eqs. 4.26, 4.37)
    f = 2 * ck / (g - 1) * ((p / pk) ** ((g - 1) / (2 * g)) - 1)
    return f, 1.0 / (rho * ck) * (p / pk) ** (-(g + 1) / (2 * g))


def star_state(left, right, gamma):
    """(p*, u*) of the star region for left/right states (rho, u, p)."""
    rl, ul, pl = left
    rr, ur, pr = right
    g = gamma
    cl, cr = math.sqrt(g * pl / rl), math.sqrt(g * pr / rr)
    if 2 * (cl + cr) / (g - 1) <= ur - ul:
        raise ValueError("vacuum is generated: no star region")
    z = (g - 1) / (2 * g)
    p = ((cl + cr - 0.5 * (g - 1) * (ur - ul)) / (cl / pl**z + cr / pr**z)) ** (1 / z)
    for _ in range(100):
        fl, dl = _f(p, rl, pl, cl, g)
        fr, dr = _f(p, rr, pr, cr, g)
        dp = (fl + fr + ur - ul) / (dl + dr)
        p_new = max(p - dp, 1e-14 * p)
        if abs(p_new - p) < 1e-14 * 0.5 * (p_new + p):
            p = p_new
            break
        p = p_new
    fl, _ = _f(p, rl, pl, cl, g)
    fr, _ = _f(p, rr, pr, cr, g)
    return p, 0.5 * (ul + ur) + 0.5 * (fr - fl)


def riemann_exact(x, t, left, right, gamma, x0=0.0):
    """Density, velocity, pressure at positions x (array) and time t > 0."""
    rl, ul, pl = left
    rr, ur, pr = right
    g = gamma
    ps, us = star_state(left, right, gamma)
    cl, cr = math.sqrt(g * pl / rl), math.sqrt(g * pr / rr)
    gm = (g - 1) / (g + 1)
    xi = (np.asarray(x, dtype=float) - x0) / t
    rho, u, p = np.empty_like(xi), np.empty_like(xi), np.empty_like(xi)
    for k, s in enumerate(xi):
        if s <= us:  # left of the contact
            if ps > pl:  # left shock
                sl = ul - cl * math.sqrt((g + 1) / (2 * g) * ps / pl + (g - 1) / (2 * g))
                if s <= sl:
                    rho[k], u[k], p[k] = rl, ul, pl
                else:
                    rho[k] = rl * (ps / pl + gm) / (gm * ps / pl + 1)
                    u[k], p[k] = us, ps
            else:  # left rarefaction
                cs_l = cl * (ps / pl) ** ((g - 1) / (2 * g))
                head, tail = ul - cl, us - cs_l
                if s <= head:
                    rho[k], u[k], p[k] = rl, ul, pl
                elif s >= tail:
                    rho[k], u[k], p[k] = rl * (ps / pl) ** (1 / g), us, ps
                else:
                    c = 2 / (g + 1) * (cl + (g - 1) / 2 * (ul - s))
                    rho[k] = rl * (c / cl) ** (2 / (g - 1))
                    u[k] = 2 / (g + 1) * (cl + (g - 1) / 2 * ul + s)
                    p[k] = pl * (c / cl) ** (2 * g / (g - 1))
        else:  # right of the contact
            if ps > pr:  # right shock
                sr = ur + cr * math.sqrt((g + 1) / (2 * g) * ps / pr + (g - 1) / (2 * g))
                if s >= sr:
                    rho[k], u[k], p[k] = rr, ur, pr
                else:
                    rho[k] = rr * (ps / pr + gm) / (gm * ps / pr + 1)
                    u[k], p[k] = us, ps
            else:
                cs_r = cr * (ps / pr) ** ((g - 1) / (2 * g))
                head, tail = ur + cr, us + cs_r
                if s >= head:
                    rho[k], u[k], p[k] = rr, ur, pr
                elif s <= tail:
                    rho[k], u[k], p[k] = rr * (ps / pr) ** (1 / g), us, ps
                else:
                    c = 2 / (g + 1) * (cr - (g - 1) / 2 * (ur - s))
                    rho[k] = rr * (c / cr) ** (2 / (g - 1))
                    u[k] = 2 / (g + 1) * (-cr + (g - 1) / 2 * ur + s)
                    p[k] = pr * (c / cr) ** (2 * g / (g - 1))
    return rho, u, p

"""sph.viscosity = "starsmasher": the hydro pair sums against a plain numpy transcription of
StarSmasher's balAV3.f (nav = 3, nintvar = 2, cubic spline; the code of Seitanakis 2019's
runs), on random particles with given rho, Omega, P, div v and curl v."""
import math

import numpy as np
import pytest

from hybrid.kernels import KERNEL_IDS
from hybrid.sph.forces import VISCOSITY_IDS, hydro_forces
from hybrid.tree import build_tree


def _dw_over_r(r, h):
    """StarSmasher's dwtab / h^5: (dW/dr) / r of the cubic spline, W = w(r/h) / (pi h^3)."""
    q = r / h
    dw = np.where(q < 1.0, -3.0 * q + 2.25 * q * q,
                  np.where(q < 2.0, -0.75 * (2.0 - q) ** 2, 0.0))
    return dw / (math.pi * h**4) / r


def _balav3(x, v, m, h, rho, omega, p, divv, curlv, alpha, beta):
    """balAV3.f's loop over each particle's neighbours (r < 2 h_i), gather and scatter."""
    n = len(m)
    f = 1.0 / omega
    por2 = p / rho**2
    c = np.sqrt(5.0 / 3.0 * por2 * rho)          # gam = 5/3 in balAV3.f
    fb = np.abs(divv) / (np.abs(divv) + np.abs(curlv) + 0.00001 * c / h)
    acc = np.zeros((n, 3))
    udot = np.zeros(n)
    alpha1, beta1 = -2.0 * alpha, 2.0 * beta
    for i in range(n):
        d = x[i] - x
        r2 = (d * d).sum(axis=1)
        nbr = np.flatnonzero((r2 < 4.0 * h[i] ** 2) & (np.arange(n) != i))
        for j in nbr:
            dx, dv = d[j], v[i] - v[j]
            rr = math.sqrt(r2[j])
            dwijin = _dw_over_r(rr, h[i])
            divin = dx @ dv
            if divin < 0.0:
                udbij = divin / (c[i] * rr) * fb[i]
                pijin = f[i] * por2[i] * (alpha1 + beta1 * udbij) * udbij
            else:
                pijin = 0.0
            csiju = f[i] * por2[i] * dwijin + 0.5 * pijin * dwijin
            udot[i] += m[j] * csiju * divin
            acc[i] -= m[j] * csiju * dx
            acc[j] += m[i] * csiju * dx
    return acc, udot, c


@pytest.mark.parametrize("seed", [1, 2])
def test_starsmasher_viscosity_equals_balav3(seed):
    rng = np.random.default_rng(seed)
    n = 400
    x = rng.uniform(-1.0, 1.0, (n, 3))
    v = rng.normal(0.0, 1.0, (n, 3))
    m = rng.uniform(0.5, 1.5, n) / n
    h = rng.uniform(0.15, 0.35, n)
    rho = rng.uniform(0.5, 2.0, n)
    omega = rng.uniform(0.8, 1.2, n)
    p = rng.uniform(0.1, 1.0, n)
    divv = rng.normal(0.0, 2.0, n)
    curlv = rng.uniform(0.0, 2.0, n)
    ref_acc, ref_du, c = _balav3(x, v, m, h, rho, omega, p, divv, curlv, 1.0, 2.0)
    acc, du, vsig = np.empty((n, 3)), np.empty(n), np.empty(n)
    hydro_forces(build_tree(x), x, v, m, h, rho, omega, p, c, divv, curlv, np.zeros(3),
                 KERNEL_IDS["cubic_spline"], 1.0, 2.0, True, VISCOSITY_IDS["starsmasher"],
                 acc, du, vsig)
    scale_a = np.abs(ref_acc).max()
    np.testing.assert_allclose(acc, ref_acc, rtol=0, atol=1e-12 * scale_a)
    np.testing.assert_allclose(du, ref_du, rtol=0, atol=1e-12 * np.abs(ref_du).max())
    # the viscosity acts: the same pass with the standard form differs
    acc_std = np.empty((n, 3))
    hydro_forces(build_tree(x), x, v, m, h, rho, omega, p, c, divv, curlv, np.zeros(3),
                 KERNEL_IDS["cubic_spline"], 1.0, 2.0, True, VISCOSITY_IDS["standard"],
                 acc_std, np.empty(n), np.empty(n))
    assert np.abs(acc_std - ref_acc).max() > 1e-3 * scale_a
    # momentum exact, energy: sum m du = -sum m v . a (the pair terms do no net work)
    assert np.all(np.abs(m @ acc) < 1e-13 * np.sum(m * np.linalg.norm(acc, axis=1)))
    work = np.sum(m * du) + np.sum(m * np.einsum("ij,ij->i", v, acc))
    assert abs(work) < 1e-12 * np.sum(m * np.abs(du))

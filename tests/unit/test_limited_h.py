"""sph.h_law = "limited": StarSmasher's limited h, thesis eq. 3.1, against a transcription of
its Fortran (advance.f90's bonetfuncd and f(i), initialize_parent.f's b_i), and its grad-h
terms against the gradient of the energy."""
from __future__ import annotations

import math

import numpy as np
import pytest

from hybrid.kernels import KERNEL_IDS, kernel_w_np
from hybrid.scene import EOSParams, SPHParams
from hybrid.sph.density import compute_density, h_from_density, h_log_slope
from hybrid.sph.hydro import Hydro
from hybrid.state import GasState
from hybrid.units import get_units

KID = KERNEL_IDS["cubic_spline"]
NNOPT = 23


def _gas(rng, n=500):
    """A clumpy cloud (a dense core in a wide halo) with masses spread by 3x, so that both
    hfloor and hceiling shape h."""
    pos = np.concatenate([rng.normal(0.0, 0.15, (n // 2, 3)),
                          rng.normal(0.0, 1.2, (n - n // 2, 3))])
    mass = rng.uniform(0.5, 1.5, n) / n
    return pos, mass


def _starsmasher_b(mass, nnopt, hfloor, hceiling, rho_ex):
    """initialize_parent.f: hp = (3/(32 pi) nnopt / anumden)^(1/3), hp = 1/(1/hp +
    1/(hceiling - hfloor)) + hfloor, aa = hceiling - hfloor, dd = hfloor,
    bb = (1/(hp - dd) - 1/aa) / rhoex^(1/3), anumden = rhoex / am."""
    anumden = rho_ex / mass
    hp = (3.0 / 32.0 / math.pi * nnopt / anumden) ** (1.0 / 3.0)
    hp = 1.0 / (1.0 / hp + 1.0 / (hceiling - hfloor)) + hfloor
    aa, dd = hceiling - hfloor, hfloor
    return aa, (1.0 / (hp - dd) - 1.0 / aa) / rho_ex ** (1.0 / 3.0), dd


def _density_sums(pos, mass, h, kid):
    """rho_i = sum_j m_j W(r_ij, h_i) and d rho_i / dh_i (centred differences), numpy."""
    def rho_at(hh):
        return np.array([np.dot(mass, kernel_w_np(np.linalg.norm(pos - pos[i], axis=1),
                                                  hh[i], kid)) for i in range(len(mass))])

    eps = 1e-6 * h
    return rho_at(h), (rho_at(h + eps) - rho_at(h - eps)) / (2.0 * eps)


def test_limited_h_equals_starsmasher_bonetfuncd_and_omega():
    """Each h solves StarSmasher's bonetfuncd residual h / (dd + 1/(1/aa + bb rho^(1/3)))
    - 1 = 0 (to 1e-9) with its b_i (initialize_parent.f, from any reference density), and
    Omega_i = 1 / f(i), f(i) = (1 + bb (h - dd)^2 rho^(-2/3) drho/dh / 3)^(-1) (to 1e-6,
    drho/dh by differences); h stays in (hfloor, hceiling) where the neighbour law would
    leave it."""
    rng = np.random.default_rng(11)
    pos, mass = _gas(rng)
    hfloor, hceiling = 0.05, 0.25
    h = h_from_density(mass, 1.0, NNOPT, hfloor, hceiling, "limited")
    rho, omega, *_ = compute_density(pos, mass, h, kid=KID, n_ngb=NNOPT, hfloor=hfloor,
                                     hceiling=hceiling, law="limited", tol=1e-12)
    rho_np, drhodh = _density_sums(pos, mass, h, KID)
    np.testing.assert_allclose(rho, rho_np, rtol=1e-10)
    aa, bb, dd = _starsmasher_b(mass, NNOPT, hfloor, hceiling,
                                rho_ex=rng.uniform(0.01, 10.0, len(mass)))
    residual = h / (dd + 1.0 / (1.0 / aa + bb * rho ** (1.0 / 3.0))) - 1.0
    assert np.max(np.abs(residual)) < 1e-9
    f = 1.0 / (1.0 + bb * (h - dd) ** 2 * rho ** (-2.0 / 3.0) * drhodh / 3.0)
    np.testing.assert_allclose(omega, 1.0 / f, rtol=1e-6)
    assert np.all((h > hfloor) & (h < hceiling))
    # both limits shape this cloud: the neighbour law would go below hfloor in the core
    # and above hceiling in the halo
    h_n = h_from_density(mass, 1.0, NNOPT)
    compute_density(pos, mass, h_n, kid=KID, n_ngb=NNOPT)
    assert h_n.min() < hfloor < hceiling < h_n.max()
    # the log slope the drifts use: -d ln h / d ln rho of the law itself
    s = h_log_slope(h, rho, mass, NNOPT, hfloor, "limited")
    e = 1e-6
    h_up = h_from_density(mass, rho * (1 + e), NNOPT, hfloor, hceiling, "limited")
    h_dn = h_from_density(mass, rho * (1 - e), NNOPT, hfloor, hceiling, "limited")
    np.testing.assert_allclose(s, -(np.log(h_up) - np.log(h_dn)) / (2 * e), rtol=1e-6)


def test_limited_h_pressure_force_is_minus_the_gradient_of_the_energy():
    """Adiabatic gas at rest under eq. 3.1: m_i a_i = -dU/dx_i with U = sum_j m_j A_j
    rho_j^(gamma - 1) / (gamma - 1) and every rho_j summed at the h of the law (centred
    differences); the grad-h factor Omega of the law is what makes this hold. Measured
    2026-12-17: 7.1e-9 of |a|; with the neighbour law's Omega in its place, 0.24."""
    rng = np.random.default_rng(5)
    pos, mass = _gas(rng, n=300)
    hfloor, hceiling, gamma = 0.05, 0.5, 5.0 / 3.0
    sph = SPHParams(kernel="cubic_spline", n_neighbours=NNOPT, hfloor=hfloor,
                    hceiling=hceiling, h_law="limited", av_alpha=0.0, av_beta=0.0)
    hydro = Hydro(sph, EOSParams(kind="ideal", gamma=gamma), get_units())
    h = h_from_density(mass, 1.0, NNOPT, hfloor, hceiling, "limited")
    law = dict(kid=KID, n_ngb=NNOPT, hfloor=hfloor, hceiling=hceiling, law="limited",
               tol=1e-13)
    rho, *_ = compute_density(pos, mass, h, **law)
    entropy = rng.uniform(0.5, 2.0, len(mass))
    gas = GasState(pos=pos.copy(), vel=np.zeros_like(pos), mass=mass,
                   u=entropy * rho ** (gamma - 1.0) / (gamma - 1.0), h=h.copy())
    hydro.compute(gas)

    def energy(p):
        hh = h.copy()
        r, *_ = compute_density(p, mass, hh, **law)
        return float(np.sum(mass * entropy * r ** (gamma - 1.0) / (gamma - 1.0)))

    errors = []
    # particles with neighbours (a lone halo particle feels no pressure force)
    pushed = np.flatnonzero(np.abs(gas.acc).max(axis=1) > 0.0)
    assert pushed.size > 0.5 * len(mass)
    for a in rng.choice(pushed, 6, replace=False):
        for k in range(3):
            step = 1e-4 * gas.h[a]
            p = pos.copy()
            p[a, k] += step
            e_plus = energy(p)
            p[a, k] -= 2 * step
            e_minus = energy(p)
            grad = -(e_plus - e_minus) / (2 * step) / mass[a]
            errors.append(abs(gas.acc[a, k] - grad) / np.abs(gas.acc[a]).max())
    assert np.all(np.isfinite(errors)) and max(errors) < 2e-8

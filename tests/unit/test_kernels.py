"""SPH kernels: normalisation and moments by quadrature, derivative consistency."""
import numpy as np
import pytest
from scipy import integrate

from hybrid.kernels import KERNEL_IDS, kernel_dwdr, kernel_w, kernel_w_dwdr_dwdh


@pytest.mark.parametrize("name", list(KERNEL_IDS))
@pytest.mark.parametrize("h", [0.37, 1.0, 2.5])
def test_normalisation_and_second_moment(name, h):
    kid = KERNEL_IDS[name]
    norm = integrate.quad(lambda r: 4 * np.pi * r**2 * kernel_w(r, h, kid), 0, 2 * h,
                          epsabs=1e-13, epsrel=1e-13, points=[h])[0]
    assert norm == pytest.approx(1.0, abs=1e-10), "int W dV"
    # the gradient's first moment: int r_x dW/dx dV = -1 (consistency of the gradient)
    m1 = integrate.quad(lambda r: 4 * np.pi / 3 * r**3 * kernel_dwdr(r, h, kid), 0, 2 * h,
                        epsabs=1e-13, epsrel=1e-13, points=[h])[0]
    assert m1 == pytest.approx(-1.0, abs=1e-10), "int x dW/dx dV"
    assert kernel_w(2 * h, h, kid) == 0.0 and kernel_w(2.01 * h, h, kid) == 0.0


@pytest.mark.parametrize("name", list(KERNEL_IDS))
def test_derivatives_match_finite_differences(name):
    kid = KERNEL_IDS[name]
    h, eps = 0.8, 1e-6
    for r in np.linspace(0.01, 1.99 * h, 37):
        w, dwdr, dwdh = kernel_w_dwdr_dwdh(r, h, kid)
        assert w == pytest.approx(kernel_w(r, h, kid), rel=1e-14)
        fd_r = (kernel_w(r + eps, h, kid) - kernel_w(r - eps, h, kid)) / (2 * eps)
        fd_h = (kernel_w(r, h + eps, kid) - kernel_w(r, h - eps, kid)) / (2 * eps)
        assert dwdr == pytest.approx(fd_r, abs=1e-7)
        assert dwdh == pytest.approx(fd_h, abs=1e-7)


@pytest.mark.parametrize("name", list(KERNEL_IDS))
def test_branch_free_softening_factors_equal_the_branched_ones(name):
    # hybrid.gravity.tree._soft_pairs evaluates the softening without branches or
    # divisions (softened_factors); it must be force_factor / potential_factor to
    # round-off everywhere: inside the kernel, at both cubic pieces' joint, at 2h, outside,
    # and at r -> 0 (where force_factor switches to its limit)
    import math

    from hybrid.kernels import force_factor, potential_factor, softened_factors

    kid = KERNEL_IDS[name]
    h = 0.37
    radii = np.concatenate([np.linspace(1e-9, 3 * h, 2001), [0.5 * h, h, 2 * h * (1 - 1e-15),
                                                             2 * h, 2 * h * (1 + 1e-15)]])
    for r in radii:
        f, p = softened_factors(r, 1.0 / r, h, 1.0 / h, kid)
        assert f == pytest.approx(force_factor(r, h, kid), rel=1e-12), r
        assert p == pytest.approx(potential_factor(r, h, kid), rel=1e-13), r
    f0, p0 = softened_factors(0.0, math.inf, h, 1.0 / h, kid)
    assert f0 == pytest.approx(force_factor(1e-9, h, kid), rel=1e-9)
    assert p0 == pytest.approx(potential_factor(0.0, h, kid), rel=1e-14)


@pytest.mark.parametrize("name", list(KERNEL_IDS))
def test_branch_free_dphi_dh_equals_the_branched_one_and_the_potential(name):
    # the density pass sums the grad-h softening term with dphi_dh_unit (polynomials in s,
    # the cubic spline's 1 / (15 s) terms cancelled by hand); it must be dphi_dh to
    # round-off at every r (both cubic pieces, the joint, 2h, beyond) and -dP/dh of the
    # potential itself
    from hybrid.kernels import dphi_dh, dphi_dh_unit, potential_factor

    kid = KERNEL_IDS[name]
    h = 0.37
    big_h = 2 * h
    scale = 2.0 / big_h**2 * 4.0
    radii = np.concatenate([np.linspace(0.0, 3 * h, 2001), [0.5 * h, h, 2 * h * (1 - 1e-15),
                                                            2 * h, 2 * h * (1 + 1e-15)]])
    for r in radii:
        u = 2.0 / big_h**2 * dphi_dh_unit(r / big_h, kid)
        assert u == pytest.approx(dphi_dh(r, h, kid), abs=1e-13 * scale), r
    for r in np.linspace(0.01, 2.5 * h, 41):
        eps = 1e-6
        fd = -(potential_factor(r, h + eps, kid) - potential_factor(r, h - eps, kid)) / (2 * eps)
        u = 2.0 / big_h**2 * dphi_dh_unit(r / big_h, kid)
        assert u == pytest.approx(fd, abs=1e-7 * scale), r
    assert dphi_dh_unit(1.0, kid) == pytest.approx(0.0, abs=1e-12)
    assert dphi_dh_unit(1.7, kid) == pytest.approx(0.0, abs=1e-12)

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

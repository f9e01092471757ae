"""Gas <-> point-mass coupling forces and proximity limits (hybrid.gravity.point_mass)."""
import numpy as np
import pytest

from hybrid.gravity.point_mass import point_mass_forces, point_mass_timestep
from hybrid.kernels import KERNEL_IDS


def _setup(n=3000, seed=2):
    rng = np.random.default_rng(seed)
    pos = rng.normal(0.0, 1.0, (n, 3))
    mass = rng.uniform(0.5, 1.5, n) / n
    pm_pos = np.array([[0.3, -0.2, 0.1], [2.0, 1.0, -1.0]])
    pm_mass = np.array([15.0, 1.2])
    pm_soft = np.array([0.2, 0.0])
    return pos, mass, pm_pos, pm_mass, pm_soft


@pytest.mark.parametrize("kernel", ["wendland_c4", "cubic_spline"])
def test_coupling_conserves_momentum_and_is_newtonian_outside(kernel):
    pos, mass, pm_pos, pm_mass, pm_soft = _setup()
    kid = KERNEL_IDS[kernel]
    acc = np.zeros_like(pos)
    pm_acc, pot, energy = point_mass_forces(pos, mass, pm_pos, pm_mass, pm_soft, kid, acc)
    total = mass @ acc + pm_mass @ pm_acc
    scale = np.sum(mass * np.linalg.norm(acc, axis=1))
    assert np.all(np.abs(total) < 1e-13 * scale)
    assert energy == pytest.approx(np.sum(mass * pot), rel=1e-13)
    # beyond 2 eps the force is Newtonian
    d = pos[:, None, :] - pm_pos[None]
    r = np.linalg.norm(d, axis=2)
    newton = -(pm_mass[None, :, None] * d / r[..., None] ** 3).sum(axis=1)
    far = np.all(r > 2 * pm_soft[None], axis=1)
    assert far.sum() > 100 and (~far).sum() > 10
    np.testing.assert_allclose(acc[far], newton[far], rtol=1e-12)
    # inside the softening of point mass 0 its pull is weaker than Newtonian, and finite
    near = r[:, 0] < 2 * pm_soft[0]
    a0 = np.zeros_like(pos)
    point_mass_forces(pos, mass, pm_pos[:1], pm_mass[:1], pm_soft[:1], kid, a0)
    newton0 = pm_mass[0] / r[near, 0] ** 2
    assert np.all(np.linalg.norm(a0[near], axis=1) <= newton0 * (1 + 1e-12))
    assert np.all(np.isfinite(a0))


def test_coupling_force_is_minus_gradient_of_potential():
    pos, mass, pm_pos, pm_mass, pm_soft = _setup(n=200)
    pos = pm_pos[0] + 0.25 * (pos / np.linalg.norm(pos, axis=1)[:, None]) * \
        np.linspace(0.05, 1.5, len(pos))[:, None]  # many inside the 2 eps = 0.4 softening
    kid = KERNEL_IDS["wendland_c4"]
    acc = np.zeros_like(pos)
    _, pot, _ = point_mass_forces(pos, mass, pm_pos, pm_mass, pm_soft, kid, acc)
    eps = 1e-6
    for ax in range(3):
        dp = pos.copy()
        dp[:, ax] += eps
        dm = pos.copy()
        dm[:, ax] -= eps
        _, pp, _ = point_mass_forces(dp, mass, pm_pos, pm_mass, pm_soft, kid, np.zeros_like(pos))
        _, pm, _ = point_mass_forces(dm, mass, pm_pos, pm_mass, pm_soft, kid, np.zeros_like(pos))
        np.testing.assert_allclose(acc[:, ax], -(pp - pm) / (2 * eps), rtol=1e-6, atol=1e-6)


def test_proximity_timestep():
    pos = np.array([[1.0, 0.0, 0.0], [0.0, 5.0, 0.0]])
    vel = np.array([[0.0, 2.0, 0.0], [0.0, 0.0, 0.0]])
    dt = point_mass_timestep(pos, vel, np.zeros((1, 3)), np.zeros((1, 3)), np.array([4.0]),
                             np.array([0.0]), 0)
    # particle 0: r / v = 0.5, sqrt(r / a) = sqrt(1 / 4) = 0.5; particle 1: sqrt(125 / 4)
    assert dt == pytest.approx(0.5, rel=1e-14)
    # inside the softening r is replaced by eps: no collapse of the step at r -> 0
    dt_soft = point_mass_timestep(np.array([[1e-8, 0, 0]]), np.array([[1.0, 0, 0]]),
                                  np.zeros((1, 3)), np.zeros((1, 3)), np.array([4.0]),
                                  np.array([0.5]), 0)
    assert dt_soft > 0.1

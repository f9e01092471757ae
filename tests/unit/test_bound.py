"""hybrid.analysis.bound: which gas is bound to the BH, to the remnant, or to neither, on
constructed states whose answers are known particle by particle."""
import numpy as np
import pytest

from hybrid.analysis.bound import (BOUND_BH, BOUND_STAR, UNBOUND, classify_bound,
                                   remnant_centre)

M_BH = 10.0
X_REM, V_REM = np.array([20.0, 0.0, 0.0]), np.array([0.0, 0.5, 0.0])


def _state(rng):
    """A remnant clump (4 Msun about X_REM, moving at V_REM), 3 Msun on circular orbits
    about the BH (r = 2; it drags the first guess of the remnant's centre, "all gas is the
    remnant", to x ~ 11, so the answer needs the iteration), and test particles of 1e-6
    Msun whose energies are chosen by hand (with a core, its mass joins the remnant).
    Returns pos, vel, mass and the expected labels without and with a 1 Msun core."""
    pos, vel, mass, want, want_core = [], [], [], [], []

    def add(x, v, m, label, label_core=None):
        pos.append(np.atleast_2d(x))
        vel.append(np.atleast_2d(v))
        k = len(pos[-1])
        mass.append(np.full(k, m / k))
        want.append(np.full(k, label))
        want_core.append(np.full(k, label if label_core is None else label_core))

    # the remnant: tight (|r| ~ 0.1) and cold, e_s ~ -40 < e_bh = 0.125 - 0.5
    add(X_REM + rng.normal(0.0, 0.05, (2000, 3)), V_REM + rng.normal(0.0, 0.01, (2000, 3)),
        4.0, BOUND_STAR)
    # circular about the BH: e_bh = -2.5, far from the remnant (e_s > 0)
    phi = rng.uniform(0.0, 2.0 * np.pi, 1000)
    ring = np.column_stack([np.cos(phi), np.sin(phi), np.zeros_like(phi)])
    v_c = np.sqrt(M_BH / 2.0)
    add(2.0 * ring, v_c * np.column_stack([-ring[:, 1], ring[:, 0], ring[:, 2]]), 3.0,
        BOUND_BH)
    m = 1e-6
    # bound to both, deeper in the remnant: 1 Rsun from it at its velocity
    # (e_s = -4, e_bh = 0.125 - 10/19 = -0.40)
    add(X_REM + [-1.0, 0.0, 0.0], V_REM, m, BOUND_STAR)
    # bound to both, deeper in the BH's well: 5 Rsun from the BH at the remnant's velocity
    # (e_bh = 0.125 - 2 = -1.875, e_s = -4/15 = -0.27)
    add([5.0, 0.0, 0.0], V_REM, m, BOUND_BH)
    # bound to the remnant only: 2 Rsun from it, 1.2 faster (e_s = 0.72 - 2 = -1.28;
    # e_bh = 0.5 * 1.7^2 - 10/20 = +0.95)
    add(X_REM + [0.0, 2.0, 0.0], V_REM + [0.0, 1.2, 0.0], m, BOUND_STAR)
    # unbound from the gas remnant alone, bound with its core: 2 Rsun out, 2.1 faster
    # (e_s = 2.205 - 4/2 = +0.205, with the 1 Msun core 2.205 - 5/2 = -0.295; e_bh =
    # 0.5 * 2.6^2 - 10/20.1 = +2.88)
    add(X_REM + [0.0, 0.0, 2.0], V_REM + [0.0, 2.1, 0.0], m, UNBOUND, BOUND_STAR)
    # escaping from both
    add([0.0, 40.0, 0.0], [0.0, 30.0, 0.0], m, UNBOUND)
    cat = np.concatenate
    return cat(pos), cat(vel), cat(mass), cat(want), cat(want_core)


def _check(b, mass, pos, want):
    np.testing.assert_array_equal(b.label, want)
    for label, got in ((BOUND_BH, b.m_bound_bh), (BOUND_STAR, b.m_bound_star),
                       (UNBOUND, b.m_unbound)):
        assert got == pytest.approx(mass[want == label].sum(), rel=1e-12, abs=1e-15)
    star = want == BOUND_STAR
    return np.sum(mass[star, None] * pos[star], axis=0), mass[star].sum()


def test_classification_of_a_constructed_state():
    pos, vel, mass, want, _ = _state(np.random.default_rng(7))
    b = classify_bound(pos, vel, mass, np.zeros(3), np.zeros(3), M_BH)
    mx, m = _check(b, mass, pos, want)
    np.testing.assert_allclose(b.remnant_pos, mx / m, rtol=1e-12)
    assert b.iterations > 1  # the first guess of the remnant held the BH's ring


def test_a_point_mass_core_belongs_to_the_remnant():
    pos, vel, mass, _, want = _state(np.random.default_rng(7))
    core = (1.0, X_REM, V_REM)
    b = classify_bound(pos, vel, mass, np.zeros(3), np.zeros(3), M_BH, core=core)
    mx, m = _check(b, mass, pos, want)  # the masses count gas only
    np.testing.assert_allclose(b.remnant_pos, (mx + 1.0 * X_REM) / (m + 1.0), rtol=1e-12)


def test_internal_energy_can_unbind():
    """include_internal adds u to both energies: the particle 1 Rsun from the remnant
    (e_s = -4, e_bh = -0.40) is unbound with u = 5."""
    pos, vel, mass, want, _ = _state(np.random.default_rng(7))
    u = np.zeros_like(mass)
    i = np.flatnonzero(mass == 1e-6)[0]
    u[i] = 5.0
    b = classify_bound(pos, vel, mass, np.zeros(3), np.zeros(3), M_BH, u,
                       include_internal=True)
    want = want.copy()
    want[i] = UNBOUND
    np.testing.assert_array_equal(b.label, want)
    b0 = classify_bound(pos, vel, mass, np.zeros(3), np.zeros(3), M_BH, u)
    assert b0.label[i] == BOUND_STAR  # mechanical energy only by default


def test_remnant_centre_ignores_gas_piled_in_the_bh_well():
    # a remnant (self-potential -6 at its core, BH potential -1) and a denser clump in the
    # BH's well (BH potential -150): the centre is the remnant's densest particle
    rho = np.array([1.0, 5.0, 2.0, 50.0, 80.0])
    pot_self = np.array([-3.0, -6.0, -5.0, -0.5, -0.4])
    pot_bh = np.array([-1.0, -1.1, -1.0, -150.0, -160.0])
    assert remnant_centre(rho, pot_self, pot_bh) == 1
    # nothing self-bound (no self-gravity): the densest particle
    assert remnant_centre(rho, np.zeros(5), pot_bh) == 4

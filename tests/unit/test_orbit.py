"""hybrid.orbit: two-body set-up on the incoming branch, analytic helpers."""
import math

import numpy as np
import pytest

from hybrid.orbit import (TwoBodyOrbit, penetration_factor, periastron_speed,
                          tidal_radius, time_to_periastron)
from hybrid.scene import scene_from_dict
from hybrid.driver import Simulation


@pytest.mark.parametrize("e", [0.0, 0.3, 0.805, 1.0, 2.0, 7.5])
def test_start_state_is_on_the_conic(e):
    q = 3.9
    r0 = q if e == 0 else (10.0 if e >= 0.8 else 5.0)
    orb = TwoBodyOrbit(15.0, 8.0, q, e, r0)
    pos, vel = orb.relative_state()
    mu = orb.total_mass
    r = np.linalg.norm(pos)
    assert r == pytest.approx(r0, rel=1e-14)
    # specific energy and angular momentum of the conic
    energy = 0.5 * vel @ vel - mu / r
    expected = -mu * (1 - e) / (2 * q)
    assert energy == pytest.approx(expected, abs=1e-13 * mu / q)
    assert np.cross(pos, vel)[2] == pytest.approx(math.sqrt(mu * q * (1 + e)), rel=1e-13)
    if e > 0:
        assert pos @ vel < 0  # incoming branch
    # centre-of-mass frame
    p, v = orb.place()
    m = np.array([orb.m1, orb.m2])
    assert np.allclose(m @ p, 0, atol=1e-13) and np.allclose(m @ v, 0, atol=1e-13)


def test_thesis_orbit_numbers():
    orb = TwoBodyOrbit(15.0, 8.0, 3.9, 1 - 3.9 / 20.0, 10.0)
    assert orb.time_to_periastron == pytest.approx(5.0306, abs=1e-4)
    assert orb.period == pytest.approx(117.18, abs=5e-3)
    assert orb.periastron_speed == pytest.approx(math.sqrt(23 * 1.805 / 3.9), rel=1e-12)


def test_tidal_helpers():
    rt = tidal_radius(3.821, 8.0, 15.0)
    assert rt == pytest.approx(3.821 * (15 / 8) ** (1 / 3))
    assert penetration_factor(3.9, 3.821, 8.0, 15.0) == pytest.approx(rt / 3.9)
    assert np.allclose(periastron_speed(np.array([1.0, 4.0]), 1.0, 2.0), [2.0, 1.0])


@pytest.mark.parametrize("e", [0.5, 2.0])
def test_time_to_periastron_is_positive(e):
    assert time_to_periastron(10.0, 3.9, e, 23.0) > 0


def test_time_to_periastron_is_continuous_across_parabola():
    """The ellipse and hyperbola formulas at e = 1 -+ 1e-6 meet Barker's parabola (each
    branch its own formula; measured 6.66e-7 relative either side, the physical change of
    t with e, d ln t / d e ~ -0.67) and order the three orbits (a more eccentric orbit
    reaches periastron sooner from the same separation)."""
    t_par = time_to_periastron(10.0, 3.9, 1.0, 23.0)
    t_ell = time_to_periastron(10.0, 3.9, 1.0 - 1e-6, 23.0)
    t_hyp = time_to_periastron(10.0, 3.9, 1.0 + 1e-6, 23.0)
    assert t_ell > t_par > t_hyp
    assert abs(t_ell / t_par - 1) < 2e-6
    assert abs(t_hyp / t_par - 1) < 2e-6


@pytest.mark.parametrize("orbit", [{"eccentricity": 1.0}, {"eccentricity": 2.0},
                                   {"semimajor_axis": -10.0}, {"semimajor_axis": 20.0}])
def test_integrated_orbit_reaches_requested_periastron(orbit):
    """REBOUND from the set-up reaches q at the analytic periastron time (1e-6 relative)."""
    scene = scene_from_dict({"star": {"point_mass": True}, "bh": {},
                             "orbit": {"periastron": 3.9, "separation": 10.0, **orbit},
                             "output": {"diagnostics_dt": 1e-3, "snapshot_dt": 100.0}})
    orb = TwoBodyOrbit.from_scene(scene)
    t_p = orb.time_to_periastron
    sim = Simulation(scene)
    sim.run(t_end=t_p)
    d = sim.diagnostics
    assert d["t"][-1] == pytest.approx(t_p, rel=1e-14)
    assert d["sep_core"][-1] == pytest.approx(3.9, rel=1e-6)
    # and no sample before it came closer
    assert d["sep_core"].min() >= 3.9 * (1 - 1e-6)

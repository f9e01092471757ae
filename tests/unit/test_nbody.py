"""hybrid.nbody.PointMasses: the arrays it hands out are the current state after every
change made through it (kept here, written to REBOUND when REBOUND needs them), REBOUND's
state is that state whenever it is read or saved, and the arrays are the caller's own."""
import numpy as np

from hybrid.nbody import PointMasses


def _rebound_state(pm):
    ps = pm.simulation.particles
    return (np.array([p.m for p in ps]), np.array([p.xyz for p in ps]),
            np.array([p.vxyz for p in ps]))


def _assert_current(pm):
    m, x, v = _rebound_state(pm)
    np.testing.assert_array_equal(pm.masses(), m)
    np.testing.assert_array_equal(pm.positions(), x)
    np.testing.assert_array_equal(pm.velocities(), v)


def test_the_arrays_follow_every_change_of_the_point_masses():
    pm = PointMasses([15.0, 8.0], [[0, 0, 0], [10, 0, 0]], [[0, 0, 0], [0, 1.2, 0]],
                     ["bh", "star"], [0.1, 0.0])
    _assert_current(pm)
    x0 = pm.positions()
    pm.integrate(2.0)
    assert not np.array_equal(pm.positions(), x0)
    _assert_current(pm)
    pm.kick(np.array([[0.0, 0.01, 0.0], [0.0, -0.02, 0.0]]))
    _assert_current(pm)
    pm.set_velocities(np.array([[0.0, 0.0, 0.1], [0.0, 1.0, 0.0]]))
    _assert_current(pm)
    pm.set_particle(0, 15.5, [0.1, 0.2, 0.3], [0.0, 0.0, 0.2])
    _assert_current(pm)
    np.testing.assert_array_equal(pm.masses(), [15.5, 8.0])
    pm.integrate(3.0)
    _assert_current(pm)
    restored = PointMasses.from_bytes(pm.to_bytes())
    _assert_current(restored)


def test_a_lone_point_mass_moves_on_a_straight_line_and_is_read_anew():
    pm = PointMasses([15.0], [[1.0, 0, 0]], [[0.5, 0, 0]], ["bh"])
    pm.positions()
    pm.integrate(2.0)
    np.testing.assert_array_equal(pm.positions(), [[2.0, 0.0, 0.0]])
    _assert_current(pm)


def test_the_arrays_handed_out_are_the_callers_own():
    pm = PointMasses([15.0, 8.0], [[0, 0, 0], [10, 0, 0]], [[0, 0, 0], [0, 1.2, 0]],
                     ["bh", "star"])
    for read in (pm.masses, pm.positions, pm.velocities):
        a = read()
        a += 1.0
        assert not np.array_equal(read(), a)
    _assert_current(pm)


def test_changes_reach_rebound_before_it_integrates_and_in_a_saved_state():
    pm = PointMasses([15.0, 8.0], [[0, 0, 0], [10, 0, 0]], [[0, 0, 0], [0, 1.2, 0]],
                     ["bh", "star"])
    ref = PointMasses([15.0, 8.0], [[0, 0, 0], [10, 0, 0]], [[0, 0, 0], [0, 1.2, 0]],
                      ["bh", "star"])
    dv = np.array([[0.0, 0.01, 0.0], [0.0, -0.02, 0.0]])
    pm.kick(dv)
    pm.kick(dv)
    # the kicks are written once, before IAS15 moves the masses: the orbit is that of
    # REBOUND given the kicked velocities directly
    for _ in range(2):
        ref.simulation.particles[0].vy += 0.01
        ref.simulation.particles[1].vy -= 0.02
    ref_v = np.array([p.vxyz for p in ref.simulation.particles])
    np.testing.assert_array_equal(pm.velocities(), ref_v)
    pm.integrate(1.5)
    ref.simulation.integrate(1.5, exact_finish_time=1)
    np.testing.assert_array_equal(pm.positions(),
                                  np.array([p.xyz for p in ref.simulation.particles]))
    pm.kick(dv)
    restored = PointMasses.from_bytes(pm.to_bytes())
    np.testing.assert_array_equal(restored.velocities(), pm.velocities())
    _assert_current(pm)

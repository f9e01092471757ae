"""hybrid.io.checkpoint and PointMasses.to_bytes/from_bytes: what a run writes, read back,
is what it had (the readers the resume command builds on)."""
from dataclasses import fields
from pathlib import Path

import h5py
import numpy as np
import pytest

import hybrid
from hybrid.bridge import Bridge
from hybrid.io.checkpoint import FORMAT_VERSION, read_checkpoint
from hybrid.nbody import PointMasses
from hybrid.state import RunState


@pytest.fixture(scope="module")
def finished(tmp_path_factory):
    out = tmp_path_factory.mktemp("ckpt") / "run"
    scene = hybrid.Scene.from_toml(
        Path(__file__).resolve().parents[2] / "data" / "scenes" / "thesis.toml",
        ["star.n_particles=300", "star.relax=false", "run.t_end=0.2",
         "orbit.periastron=1.0", "orbit.separation=2.0", "output.diagnostics_dt=0.1"])
    sim = hybrid.Simulation(scene, out).run()
    return sim, out / "checkpoint.h5"


def test_checkpoint_round_trip(finished):
    sim, path = finished
    run, text, blob, stages = read_checkpoint(path)
    assert text == sim.scene.to_toml()
    for f in fields(RunState):
        if f.name != "gas":
            assert getattr(run, f.name) == getattr(sim.state, f.name), f.name
    for name, a in sim.gas.arrays().items():
        np.testing.assert_array_equal(getattr(run.gas, name), a, err_msg=name)
    # the stages' own arrays and the split
    assert set(stages) == {"sph.hydro", "gravity.tree", "gravity.point_mass", "bridge"}
    assert stages["sph.hydro"]["_row_len"] == sim.hydro._row_len
    np.testing.assert_array_equal(stages["gravity.point_mass"]["pm_acc"], sim.coupling.pm_acc)
    np.testing.assert_array_equal(stages["gravity.tree"]["g_ref"], sim.gravity.g_ref)
    np.testing.assert_array_equal(stages["gravity.point_mass"]["acc"], sim.coupling.acc)
    sp = sim.bridge.state
    for name in ("level", "acc_lv", "du_lv", "r_switch"):
        np.testing.assert_array_equal(stages["bridge"][name], getattr(sp, name), err_msg=name)
    assert stages["bridge"]["dt_next"] == sp.dt_next
    assert stages["bridge"]["dt_sub_next"] == sp.dt_sub_next
    assert sp.fast.any()  # the BH starts inside the star: the split is in the file
    # REBOUND's state, IAS15's internals included
    pm = PointMasses.from_bytes(blob)
    assert pm.kinds == sim.points.kinds and pm.t == sim.points.t
    np.testing.assert_array_equal(pm.positions(), sim.points.positions())
    np.testing.assert_array_equal(pm.velocities(), sim.points.velocities())
    np.testing.assert_array_equal(pm.softenings, sim.points.softenings)


def test_a_split_saved_before_levels_restores_as_one_level(finished):
    # checkpoints written before 2026-12-18 hold the fast mask and one fast part
    sim, path = finished
    saved = read_checkpoint(path)[3]["bridge"]
    old = dict(fast=saved["level"] > 0, acc_fast=saved["acc_lv"].sum(axis=0),
               du_fast=saved["du_lv"].sum(axis=0), r_switch=saved["r_switch"],
               dt_next=saved["dt_next"], dt_sub_next=saved["dt_sub_next"])
    bridge = Bridge(sim.scene.timestep, sim.hydro)
    bridge.restore(old)
    sp = bridge.state
    assert sp.n_levels == 1 and sp.level.dtype == np.int8
    np.testing.assert_array_equal(sp.fast, old["fast"])
    np.testing.assert_array_equal(sp.acc_lv[0], old["acc_fast"])
    np.testing.assert_array_equal(sp.du_lv[0], old["du_fast"])
    assert sp.dt_next == old["dt_next"] and sp.dt_sub_next == old["dt_sub_next"]


def test_point_masses_continue_exactly_from_their_bytes():
    pm = PointMasses([15.0, 8.0], [[0, 0, 0], [10, 0, 0]], [[0, 0, 0], [0, 1.2, 0]],
                     ["bh", "star"], [0.1, 0.0])
    pm.integrate(3.0)
    copy = PointMasses.from_bytes(pm.to_bytes())
    pm.integrate(7.5)
    copy.integrate(7.5)
    np.testing.assert_array_equal(copy.positions(), pm.positions())
    np.testing.assert_array_equal(copy.velocities(), pm.velocities())
    assert copy.steps_done == pm.steps_done


def test_other_formats_are_refused(finished, tmp_path):
    _, path = finished
    bad = tmp_path / "old.h5"
    bad.write_bytes(path.read_bytes())
    with h5py.File(bad, "a") as f:
        f.attrs["format_version"] = FORMAT_VERSION - 1
    with pytest.raises(ValueError, match="checkpoint format"):
        read_checkpoint(bad)

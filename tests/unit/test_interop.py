"""Snapshots open in yt (gadget_hdf5 frontend) and pynbody with the right values and units:
the DESIGN.md snapshot layout is a contract with these tools.

Each field is compared with the array it was written from (random and distinct per field,
tests/unit/snapshot_source.py), converted to cgs by hybrid.units, so a field swapped or
mislabelled by the writer, or a unit the reader gets wrong, fails here.
"""
from pathlib import Path

import numpy as np
import pytest

import hybrid
from hybrid.io.snapshot import read_snapshot, write_snapshot, yt_unit_base
from hybrid.units import get_units

from snapshot_source import snapshot_source

yt = pytest.importorskip("yt", reason="yt is part of the dev install; pip install -e '.[dev]'")
pynbody = pytest.importorskip("pynbody", reason="pynbody is part of the dev install")

SCENES = Path(__file__).resolve().parents[2] / "data" / "scenes"
RTOL = 1e-12  # unit conversions by one constant factor each


def _cgs(units):
    """Code unit -> cgs factor of each snapshot field (None: dimensionless)."""
    return {"Coordinates": units.rsun_cm, "Velocities": units.velocity_cm_per_s,
            "Masses": units.msun_g, "InternalEnergy": units.specific_energy_erg_per_g,
            "Density": units.density_g_per_cm3, "SmoothingLength": units.rsun_cm}


@pytest.fixture(scope="module")
def written(tmp_path_factory):
    units = get_units("starsmasher")
    gas, pts = snapshot_source()
    path = write_snapshot(tmp_path_factory.mktemp("snap") / "snap_0003.h5", time=4.25,
                          units=units, gas=gas, point_masses=pts, accretion_rate=2.5e-6)
    return path, units, gas, pts


def _by_id(ids):
    return np.argsort(np.asarray(ids, dtype=np.int64))


def test_yt_reads_every_field_in_physical_units(written):
    path, units, gas, pts = written
    ds = yt.load(str(path), unit_base=yt_unit_base(units))
    ad = ds.all_data()
    o = _by_id(ad["PartType0", "ParticleIDs"].d)
    src = _by_id(gas.ids)
    np.testing.assert_array_equal(ad["PartType0", "ParticleIDs"].d[o].astype(np.int64),
                                  gas.ids[src])
    cgs_unit = {"Coordinates": "cm", "Velocities": "cm/s", "Masses": "g",
                "InternalEnergy": "erg/g", "Density": "g/cm**3", "SmoothingLength": "cm"}
    factors = _cgs(units)
    for name, attr in (("Coordinates", "pos"), ("Velocities", "vel"), ("Masses", "mass"),
                       ("InternalEnergy", "u"), ("Density", "rho"), ("SmoothingLength", "h")):
        got = ad["PartType0", name].to(cgs_unit[name]).d[o]
        np.testing.assert_allclose(got, getattr(gas, attr)[src] * factors[name], rtol=RTOL,
                                   err_msg=name)
    for name, attr in (("MeanMolecularWeight", "mu"), ("FeedbackHeating", "du_fb")):
        np.testing.assert_allclose(ad["PartType0", name].d[o], getattr(gas, attr)[src],
                                   rtol=RTOL, err_msg=name)
    # the BH (PartType5) and the other point masses (PartType4), IDs in kinds order
    for ptype, idx in (("PartType5", [0]), ("PartType4", [1, 2])):
        o = _by_id(ad[ptype, "ParticleIDs"].d)
        np.testing.assert_allclose(ad[ptype, "Masses"].to("g").d[o],
                                   pts["masses"][idx] * units.msun_g, rtol=RTOL)
        np.testing.assert_allclose(ad[ptype, "Coordinates"].to("cm").d[o],
                                   pts["positions"][idx] * units.rsun_cm, rtol=RTOL)
        np.testing.assert_allclose(ad[ptype, "Velocities"].to("cm/s").d[o],
                                   pts["velocities"][idx] * units.velocity_cm_per_s,
                                   rtol=RTOL)
    assert ad["PartType5", "AccretionRate"].d.tolist() == [2.5e-6]
    assert float(ds.current_time.to("s")) == pytest.approx(4.25 * units.time_s, rel=1e-12)


def test_pynbody_reads_every_field_in_physical_units(written):
    path, units, gas, pts = written
    f = pynbody.load(str(path))
    assert len(f.gas) == gas.n and len(f.bh) == 1 and len(f.star) == 2
    o = _by_id(f.gas["iord"])
    src = _by_id(gas.ids)
    np.testing.assert_array_equal(np.asarray(f.gas["iord"])[o], gas.ids[src])
    factors = _cgs(units)
    for key, name, attr, unit in (("pos", "Coordinates", "pos", "cm"),
                                  ("vel", "Velocities", "vel", "cm s**-1"),
                                  ("mass", "Masses", "mass", "g"),
                                  ("rho", "Density", "rho", "g cm**-3"),
                                  ("u", "InternalEnergy", "u", "erg g**-1"),
                                  ("smooth", "SmoothingLength", "h", "cm")):
        got = np.asarray(f.gas[key].in_units(unit))[o]
        np.testing.assert_allclose(got, getattr(gas, attr)[src] * factors[name], rtol=1e-6,
                                   err_msg=key)
    for key, attr in (("MeanMolecularWeight", "mu"), ("FeedbackHeating", "du_fb")):
        np.testing.assert_allclose(np.asarray(f.gas[key])[o], getattr(gas, attr)[src],
                                   rtol=RTOL, err_msg=key)
    for fam, idx in ((f.bh, [0]), (f.star, [1, 2])):
        o = _by_id(fam["iord"])
        np.testing.assert_allclose(np.asarray(fam["mass"].in_units("g"))[o],
                                   pts["masses"][idx] * units.msun_g, rtol=1e-6)
        np.testing.assert_allclose(np.asarray(fam["pos"].in_units("cm"))[o],
                                   pts["positions"][idx] * units.rsun_cm, rtol=1e-6)


def test_a_run_writes_its_final_state(tmp_path):
    """The last snapshot of a coupled run holds the simulation's gas and point masses."""
    out = tmp_path / "thesis"
    scene = hybrid.Scene.from_toml(
        SCENES / "thesis.toml",
        ["star.n_particles=300", "star.relax=false", "run.t_end=0.05",
         "output.diagnostics_dt=0.05", "output.snapshot_dt=0.05"])
    sim = hybrid.Simulation(scene, out).run()
    snap = read_snapshot(out / "snapshots" / "snap_0001.h5")
    assert snap["time"] == sim.t
    for name, attr in (("Coordinates", "pos"), ("Velocities", "vel"), ("Masses", "mass"),
                       ("ParticleIDs", "ids"), ("InternalEnergy", "u"), ("Density", "rho"),
                       ("SmoothingLength", "h"), ("MeanMolecularWeight", "mu"),
                       ("FeedbackHeating", "du_fb")):
        np.testing.assert_array_equal(snap["gas"][name], getattr(sim.gas, attr), err_msg=name)
    pm = sim.point_mass_state()
    np.testing.assert_array_equal(snap["bh"]["Coordinates"], pm["positions"])
    np.testing.assert_array_equal(snap["bh"]["Velocities"], pm["velocities"])
    ds = yt.load(str(out / "snapshots" / "snap_0001.h5"),
                 unit_base=yt_unit_base(get_units(scene.units.constants)))
    assert ds.all_data()["PartType0", "Density"].shape == (sim.gas.n,)

"""hybrid.io.snapshot: GADGET/SWIFT layout that yt (gadget_hdf5) and pynbody open.

Every field is written from random, distinct source arrays and read back through h5py
(here) and through yt and pynbody (tests/unit/test_interop.py), so a writer that swaps two
fields (Density and SmoothingLength, say) or drops one fails.
"""
import h5py
import numpy as np
import pytest

from hybrid.io.snapshot import (POINT_MASS_ID_OFFSET, read_snapshot, write_snapshot,
                                yt_unit_base)
from hybrid.scene import scene_from_dict
from hybrid.units import get_units

from snapshot_source import GAS_FIELDS, POINT_FIELDS, snapshot_source


def test_layout(tmp_path):
    units = get_units("iau")
    scene = scene_from_dict({"star": {"point_mass": True}, "bh": {},
                             "orbit": {"semimajor_axis": 20.0}})
    gas, pts = snapshot_source()
    path = write_snapshot(tmp_path / "snap_0000.h5", time=1.25, units=units, scene=scene,
                          gas=gas, point_masses=pts, accretion_rate=1e-9)
    with h5py.File(path) as f:
        hdr = f["Header"].attrs
        assert list(hdr["NumPart_ThisFile"]) == [gas.n, 0, 0, 0, 2, 1]
        assert list(hdr["NumPart_Total"]) == [gas.n, 0, 0, 0, 2, 1]
        assert np.all(hdr["MassTable"] == 0) and hdr["NumFilesPerSnapshot"] == 1
        assert hdr["BoxSize"] == 0.0 and hdr["Time"] == 1.25
        for cosmo in ("Omega0", "OmegaLambda", "HubbleParam"):
            assert cosmo not in hdr
        assert f["Units"].attrs["UnitLength_in_cm"] == units.rsun_cm
        assert f["Units"].attrs["UnitTime_in_s"] == pytest.approx(units.time_s)
        assert f["Parameters"].attrs["bh:mass"] == 15.0
    assert not list(tmp_path.glob(".*tmp"))  # atomic write left no temporary file


def test_every_field_round_trips_through_h5py(tmp_path):
    gas, pts = snapshot_source()
    path = write_snapshot(tmp_path / "snap.h5", time=2.5, units=get_units("starsmasher"),
                          gas=gas, point_masses=pts, accretion_rate=3e-7, box_size=0.0)
    snap = read_snapshot(path)
    assert snap["time"] == 2.5
    assert set(snap["gas"]) == set(GAS_FIELDS)
    for name, attr in GAS_FIELDS.items():
        np.testing.assert_array_equal(snap["gas"][name], getattr(gas, attr), err_msg=name)
    # PartType5: the BH (kinds[0]); PartType4: the other point masses, in their order
    bh, other = [0], [1, 2]
    for group, idx in (("bh", bh), ("points", other)):
        for name, key in POINT_FIELDS.items():
            np.testing.assert_array_equal(snap[group][name], pts[key][idx],
                                          err_msg=f"{group} {name}")
        np.testing.assert_array_equal(snap[group]["ParticleIDs"],
                                      POINT_MASS_ID_OFFSET + np.array(idx))
    assert snap["bh"]["AccretionRate"].tolist() == [3e-7]
    assert [k.decode() for k in snap["points"]["Kind"]] == ["core", "companion"]
    ids = np.concatenate([snap["gas"]["ParticleIDs"], snap["bh"]["ParticleIDs"],
                          snap["points"]["ParticleIDs"]])
    assert len(np.unique(ids)) == len(ids)


def test_yt_unit_base_has_specific_energy():
    ub = yt_unit_base(get_units("starsmasher"))
    assert set(ub) >= {"length", "mass", "velocity", "specific_energy"}

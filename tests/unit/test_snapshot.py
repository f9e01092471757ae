"""hybrid.io.snapshot: GADGET/SWIFT layout that yt (gadget_hdf5) and pynbody open."""
import h5py
import numpy as np
import pytest

from hybrid.io.snapshot import read_snapshot, write_snapshot, yt_unit_base
from hybrid.scene import scene_from_dict
from hybrid.state import GasState
from hybrid.units import get_units


def _gas(n=7):
    rng = np.random.default_rng(1)
    return GasState(pos=rng.normal(size=(n, 3)), vel=rng.normal(size=(n, 3)),
                    mass=np.full(n, 0.1), u=np.full(n, 2.0), h=np.full(n, 0.3),
                    rho=np.full(n, 1.5))


def test_layout_and_round_trip(tmp_path):
    units = get_units("iau")
    scene = scene_from_dict({"star": {"point_mass": True}, "bh": {},
                             "orbit": {"semimajor_axis": 20.0}})
    pts = {"masses": np.array([15.0, 8.0]), "positions": np.eye(2, 3),
           "velocities": np.zeros((2, 3)), "kinds": ["bh", "star"],
           "softenings": np.array([0.1, 0.0])}
    gas = _gas()
    path = write_snapshot(tmp_path / "snap_0000.h5", time=1.25, units=units, scene=scene,
                          gas=gas, point_masses=pts, accretion_rate=1e-9)
    with h5py.File(path) as f:
        hdr = f["Header"].attrs
        assert list(hdr["NumPart_ThisFile"]) == [7, 0, 0, 0, 1, 1]
        assert list(hdr["NumPart_Total"]) == [7, 0, 0, 0, 1, 1]
        assert np.all(hdr["MassTable"] == 0) and hdr["NumFilesPerSnapshot"] == 1
        assert hdr["BoxSize"] == 0.0 and hdr["Time"] == 1.25
        for cosmo in ("Omega0", "OmegaLambda", "HubbleParam"):
            assert cosmo not in hdr
        assert f["Units"].attrs["UnitLength_in_cm"] == units.rsun_cm
        assert f["Units"].attrs["UnitTime_in_s"] == pytest.approx(units.time_s)
        for name in ("Coordinates", "Velocities", "Masses", "ParticleIDs", "InternalEnergy",
                     "Density", "SmoothingLength", "MeanMolecularWeight", "FeedbackHeating"):
            assert name in f["PartType0"]
        assert f["PartType0/Coordinates"].shape == (7, 3)
        for name in ("Coordinates", "Velocities", "Masses", "ParticleIDs", "AccretionRate"):
            assert name in f["PartType5"]
        assert f["Parameters"].attrs["bh:mass"] == 15.0
    snap = read_snapshot(path)
    assert np.array_equal(snap["gas"]["Coordinates"], gas.pos)
    assert snap["bh"]["AccretionRate"][0] == 1e-9
    ids = np.concatenate([snap["gas"]["ParticleIDs"], snap["bh"]["ParticleIDs"],
                          snap["points"]["ParticleIDs"]])
    assert len(np.unique(ids)) == len(ids)
    assert not list(tmp_path.glob(".*tmp"))  # atomic write left no temporary file


def test_yt_unit_base_has_specific_energy():
    ub = yt_unit_base(get_units("starsmasher"))
    assert set(ub) >= {"length", "mass", "velocity", "specific_energy"}

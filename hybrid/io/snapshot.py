"""HDF5 snapshots in the GADGET/SWIFT layout, readable by yt (gadget_hdf5) and pynbody.

Layout (DESIGN.md "Snapshots"):

* ``/Header``: NumPart_ThisFile[6], NumPart_Total[6], NumPart_Total_HighWord[6], MassTable[6]
  (all 0: per-particle ``Masses``), Time, Redshift = 0, NumFilesPerSnapshot = 1, BoxSize
  (0 when not periodic), Flag_* = 0. No Omega0 / OmegaLambda / HubbleParam: with them yt
  demands cosmology and pynbody turns the snapshot cosmological.
* ``/Units``: UnitLength_in_cm, UnitMass_in_g, UnitVelocity_in_cm_per_s, UnitTime_in_s
  (pynbody reads these; yt does not: :func:`yt_load` passes them, see there).
* ``/Parameters``: the resolved scene, one attribute ``section:key`` per key (SWIFT style)
  and the TOML text in ``scene_toml``.
* ``/PartType0`` gas: Coordinates, Velocities, Masses, ParticleIDs, InternalEnergy, Density,
  SmoothingLength, MeanMolecularWeight, FeedbackHeating.
* ``/PartType4`` other point masses (a point-mass star, a stellar core, companions):
  Coordinates, Velocities, Masses, ParticleIDs, Softening, Kind.
* ``/PartType5`` black holes: Coordinates, Velocities, Masses, ParticleIDs, AccretionRate.

Writes are atomic: the file is written under a temporary name and renamed.
"""
from __future__ import annotations

import os
from pathlib import Path

import h5py
import numpy as np

from hybrid.io.atomic import atomic_path

__all__ = ["write_snapshot", "read_snapshot", "yt_unit_base", "yt_load", "YT_KERNELS", "attr_str",
           "POINT_MASS_ID_OFFSET"]

# Point masses get IDs above every gas ID so that IDs are unique across particle types.
POINT_MASS_ID_OFFSET = 1_000_000_000


def write_snapshot(path, *, time: float, units, scene=None, gas=None, point_masses=None,
                   accretion_rate: float = 0.0, box_size: float = 0.0) -> Path:
    """Write one snapshot file atomically and return its path.

    ``gas`` is a :class:`hybrid.state.GasState` (or None); ``point_masses`` a dict of arrays
    ``masses (n,), positions (n, 3), velocities (n, 3), kinds (n,), softenings (n,)``.
    """
    path = Path(path)
    npart = [0] * 6
    if gas is not None:
        npart[0] = gas.n
    bh_idx, other_idx = [], []
    if point_masses is not None:
        for i, k in enumerate(point_masses["kinds"]):
            (bh_idx if k == "bh" else other_idx).append(i)
        npart[5], npart[4] = len(bh_idx), len(other_idx)
    with atomic_path(path) as tmp:
        with h5py.File(tmp, "w") as f:
            hdr = f.create_group("Header")
            hdr.attrs["NumPart_ThisFile"] = np.array(npart, dtype=np.int32)
            hdr.attrs["NumPart_Total"] = np.array(npart, dtype=np.uint32)
            hdr.attrs["NumPart_Total_HighWord"] = np.zeros(6, dtype=np.uint32)
            hdr.attrs["MassTable"] = np.zeros(6, dtype=np.float64)
            hdr.attrs["Time"] = float(time)
            hdr.attrs["Redshift"] = 0.0
            hdr.attrs["NumFilesPerSnapshot"] = np.int32(1)
            hdr.attrs["BoxSize"] = float(box_size)
            for flag in ("Flag_Sfr", "Flag_Cooling", "Flag_Feedback", "Flag_StellarAge",
                         "Flag_Metals", "Flag_DoublePrecision"):
                hdr.attrs[flag] = np.int32(1 if flag == "Flag_DoublePrecision" else 0)
            u = f.create_group("Units")
            for k in ("UnitLength_in_cm", "UnitMass_in_g", "UnitVelocity_in_cm_per_s",
                      "UnitTime_in_s"):
                u.attrs[k] = units.as_dict()[k]
            u.attrs["UnitCurrent_in_cgs"] = 1.0
            u.attrs["UnitTemp_in_cgs"] = 1.0
            u.attrs["ConstantSet"] = units.name
            par = f.create_group("Parameters")
            if scene is not None:
                par.attrs["scene_toml"] = scene.to_toml()
                for sec, values in scene.to_dict().items():
                    for k, v in values.items():
                        par.attrs[f"{sec}:{k}"] = v
            if gas is not None:
                g = f.create_group("PartType0")
                g["Coordinates"] = gas.pos
                g["Velocities"] = gas.vel
                g["Masses"] = gas.mass
                g["ParticleIDs"] = gas.ids
                g["InternalEnergy"] = gas.u
                g["Density"] = gas.rho
                g["SmoothingLength"] = gas.h
                g["MeanMolecularWeight"] = gas.mu
                g["FeedbackHeating"] = gas.du_fb
            if point_masses is not None:
                for ptype, idx in ((5, bh_idx), (4, other_idx)):
                    if not idx:
                        continue
                    g = f.create_group(f"PartType{ptype}")
                    idx = np.asarray(idx)
                    g["Coordinates"] = point_masses["positions"][idx]
                    g["Velocities"] = point_masses["velocities"][idx]
                    g["Masses"] = point_masses["masses"][idx]
                    g["ParticleIDs"] = (POINT_MASS_ID_OFFSET + idx).astype(np.int64)
                    g["Softening"] = point_masses["softenings"][idx]
                    if ptype == 5:
                        g["AccretionRate"] = np.full(len(idx), float(accretion_rate))
                    else:
                        g["Kind"] = np.array([point_masses["kinds"][i] for i in idx],
                                             dtype="S16")
    return path


def read_snapshot(path: str | os.PathLike) -> dict:
    """Read a snapshot into plain dicts: {"time", "header", "units", "gas", "bh", "points"}."""
    out = {"gas": None, "bh": None, "points": None}
    with h5py.File(path, "r") as f:
        out["header"] = {k: v for k, v in f["Header"].attrs.items()}
        out["time"] = float(f["Header"].attrs["Time"])
        out["units"] = {k: v for k, v in f["Units"].attrs.items()}
        out["parameters"] = {k: v for k, v in f["Parameters"].attrs.items()}
        for key, grp in (("gas", "PartType0"), ("points", "PartType4"), ("bh", "PartType5")):
            if grp in f:
                out[key] = {k: f[grp][k][()] for k in f[grp]}
    return out


def yt_unit_base(units) -> dict:
    """``unit_base`` for ``yt.load(path, unit_base=...)``: yt's gadget_hdf5 frontend ignores
    /Units, and without ``specific_energy`` its temperatures come out wrong."""
    d = units.as_dict()
    return {
        "length": (d["UnitLength_in_cm"], "cm"),
        "mass": (d["UnitMass_in_g"], "g"),
        "velocity": (d["UnitVelocity_in_cm_per_s"], "cm/s"),
        "specific_energy": (units.specific_energy_erg_per_g, "erg/g"),
    }


def attr_str(attrs, key: str, default: str) -> str:
    """A string attribute of a snapshot (h5py gives str or bytes, by how it was written)."""
    v = attrs.get(key, default)
    return v.decode() if isinstance(v, bytes) else str(v)


# hybrid.kernels' names -> yt's (yt.utilities.lib.pixelization_routines); both Wendland C4
# and M4 are the same functions of r/H on the support H
YT_KERNELS = {"wendland_c4": "wendland4", "cubic_spline": "cubic"}


def yt_load(path: str | os.PathLike, **kwargs):
    """Open a snapshot in yt (gadget_hdf5 frontend) with what yt cannot take from the file:

    * the units, from ``/Units`` (:func:`yt_unit_base`: yt ignores the group);
    * the kernel, from ``/Parameters`` ``sph:kernel`` (yt assumes the cubic spline);
    * the kernel's support: yt, like GADGET (Springel 2005, MNRAS 364, 1105, eq. 4), takes
      SmoothingLength as the radius H where the kernel ends; ours is h with H = 2h
      (hybrid.kernels, the StarSmasher convention), so ``("PartType0",
      "smoothing_length")``, which yt's SPH projections and slices use, is 2 SmoothingLength.
      Without it a projected column density comes out with each particle's mass spread over
      a quarter of its true area.

    ``kwargs`` go to ``yt.load``. Fields read from the file (``("PartType0",
    "SmoothingLength")``, ``("gas", "density")``) keep their stored values."""
    import yt

    from hybrid.units import get_units

    with h5py.File(path, "r") as f:
        constants = attr_str(f["Units"].attrs, "ConstantSet", "iau")
        kernel = attr_str(f["Parameters"].attrs, "sph:kernel", "wendland_c4")
    kwargs.setdefault("unit_base", yt_unit_base(get_units(constants)))
    kwargs.setdefault("kernel_name", YT_KERNELS[kernel])
    ds = yt.load(str(path), **kwargs)

    def _support(field, data):
        return 2.0 * data["PartType0", "SmoothingLength"]

    ds.add_field(("PartType0", "smoothing_length"), function=_support,
                 sampling_type="particle", units="code_length", force_override=True)
    return ds

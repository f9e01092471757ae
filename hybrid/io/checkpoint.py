"""checkpoint.h5: everything an exact restart needs, written atomically.

Holds the run clock and counters (:class:`hybrid.state.RunState`), the gas arrays a restart
needs (``GasState.RESTART``), the complete REBOUND state (pickled by :mod:`hybrid.nbody`, so
IAS15's internal step history is kept), and the resolved scene.
"""
from __future__ import annotations

from dataclasses import fields
import json
import os

import h5py
import numpy as np

from hybrid.io.atomic import atomic_path
from hybrid.state import GasState, RunState

__all__ = ["write_checkpoint", "read_checkpoint"]

FORMAT_VERSION = 1


def write_checkpoint(path, run: RunState, scene, point_mass_blob: bytes | None) -> None:
    with atomic_path(path) as tmp:
        with h5py.File(tmp, "w") as f:
            f.attrs["format_version"] = FORMAT_VERSION
            f.attrs["scene_toml"] = scene.to_toml()
            clock = f.create_group("run")
            for fl in fields(RunState):
                if fl.name in ("gas", "extra"):
                    continue
                clock.attrs[fl.name] = getattr(run, fl.name)
            clock.attrs["extra_json"] = json.dumps(run.extra)
            if run.gas is not None:
                g = f.create_group("gas")
                for name in GasState.RESTART:
                    g[name] = getattr(run.gas, name)
            if point_mass_blob is not None:
                f["point_masses"] = np.void(point_mass_blob)


def read_checkpoint(path: str | os.PathLike):
    """Return (RunState, scene_toml_text, point_mass_blob or None)."""
    with h5py.File(path, "r") as f:
        kw = {k: (v.item() if hasattr(v, "item") else v) for k, v in f["run"].attrs.items()
              if k != "extra_json"}
        run = RunState(**kw, extra=json.loads(f["run"].attrs["extra_json"]))
        if "gas" in f:
            run.gas = GasState(**{k: f["gas"][k][()] for k in f["gas"]})
        blob = f["point_masses"][()].tobytes() if "point_masses" in f else None
        text = f.attrs["scene_toml"]
    return run, text, blob

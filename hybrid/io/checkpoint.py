"""checkpoint.h5: everything an exact restart needs, written atomically.

Holds the run clock and counters (:class:`hybrid.state.RunState`), every gas array
(:class:`hybrid.state.GasState`: the primary state, what the last force evaluation derived
from it and the slow derivatives the next step starts from), the per-particle arrays the
stages and the Bridge's split keep (``Stage.ARRAYS``; the split's next step and substep), the
complete REBOUND state (pickled by :mod:`hybrid.nbody`, so IAS15's internal step history is
kept), and the resolved scene.

Layout: attributes ``format_version``, ``scene_toml``; group ``run`` (attributes: the clock,
``extra_json``); group ``gas`` (one dataset per GasState field); group ``stages/<name>`` (one
dataset per array or scalar); dataset ``point_masses`` (the REBOUND blob, opaque bytes).
"""
from __future__ import annotations

from dataclasses import fields
import json
import os

import h5py
import numpy as np

from hybrid.io.atomic import atomic_path
from hybrid.state import GasState, RunState

__all__ = ["write_checkpoint", "read_checkpoint", "FORMAT_VERSION"]

FORMAT_VERSION = 3


def write_checkpoint(path, run: RunState, scene, point_mass_blob: bytes | None,
                     stage_arrays: dict[str, dict[str, np.ndarray]] | None = None) -> None:
    """Write ``run`` (with its gas), the scene, the REBOUND blob and ``stage_arrays``
    ({stage name: {array name: array}}) to ``path`` atomically."""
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
                for name, a in run.gas.arrays().items():
                    g[name] = a
            for stage, arrays in (stage_arrays or {}).items():
                g = f.create_group(f"stages/{stage}")
                for name, a in arrays.items():
                    g[name] = a
            if point_mass_blob is not None:
                f["point_masses"] = np.void(point_mass_blob)


def read_checkpoint(path: str | os.PathLike):
    """Return (RunState with its gas, scene_toml_text, point_mass_blob or None,
    {stage name: {array name: array}})."""
    with h5py.File(path, "r") as f:
        version = int(f.attrs["format_version"])
        if version != FORMAT_VERSION:
            raise ValueError(f"{path}: checkpoint format {version}, this version reads "
                             f"{FORMAT_VERSION}")
        kw = {k: (v.item() if hasattr(v, "item") else v) for k, v in f["run"].attrs.items()
              if k != "extra_json"}
        run = RunState(**kw, extra=json.loads(f["run"].attrs["extra_json"]))
        if "gas" in f:
            run.gas = GasState(**{k: f["gas"][k][()] for k in f["gas"]})
        stages = {}
        if "stages" in f:
            for name, g in f["stages"].items():
                stages[name] = {k: g[k][()] for k in g}
        blob = f["point_masses"][()].tobytes() if "point_masses" in f else None
        text = f.attrs["scene_toml"]
    return run, text, blob, stages

"""Input/output: atomic writes, HDF5 snapshots (GADGET/SWIFT layout), diagnostics, checkpoints.

``hybrid.io.yt_load(path)`` opens a snapshot in yt with its units, kernel and smoothing
lengths set (hybrid.io.snapshot.yt_load)."""
from hybrid.io.snapshot import yt_load

__all__ = ["yt_load"]

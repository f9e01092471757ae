"""Input/output: atomic writes, HDF5 snapshots (GADGET/SWIFT layout), diagnostics, checkpoints."""

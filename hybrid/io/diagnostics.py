"""diagnostics.csv: one row per output interval and one at the end, code units.

The column set is a contract (DESIGN.md): at least t, dt, steps, e_kin, e_pot, e_int, e_tot,
e_fb_cum, px, py, pz, mdot_bondi, mdot_edd, mdot_bh, edot_fb, edot_fb_deposited, n_fb, bh_mass,
sep_core. Rows are appended and flushed one line at a time so a crashed or running job can be
read; the header is written once.
"""
from __future__ import annotations

import csv
import os
from pathlib import Path

import numpy as np

__all__ = ["COLUMNS", "DiagnosticsWriter", "read_diagnostics"]

COLUMNS = ("t", "dt", "steps", "e_kin", "e_pot", "e_int", "e_tot", "e_fb_cum",
           "px", "py", "pz", "lz", "mdot_bondi", "mdot_edd", "mdot_bh", "edot_fb",
           "edot_fb_deposited", "n_fb", "rho_bh", "cs2_bh", "vrel2_bh", "bh_mass", "sep_core",
           "m_bound_bh", "m_bound_star", "m_unbound",
           "bh_x", "bh_y", "bh_z", "rem_x", "rem_y", "rem_z", "n_sub", "n_fast",
           "e_acc_cum", "m_acc_cum", "n_acc", "bh_sx", "bh_sy", "bh_sz")


class DiagnosticsWriter:
    """Appends rows (dicts keyed by COLUMNS; missing values are written as 0)."""

    def __init__(self, path: str | os.PathLike, columns=COLUMNS, append: bool = False):
        self.path = Path(path)
        self.columns = tuple(columns)
        new = not (append and self.path.exists())
        self._fh = open(self.path, "w" if new else "a", newline="")
        self._w = csv.writer(self._fh)
        if new:
            self._w.writerow(self.columns)
            self._fh.flush()

    def write(self, row: dict) -> None:
        unknown = set(row) - set(self.columns)
        if unknown:
            raise KeyError(f"unknown diagnostics columns {sorted(unknown)}")
        self._w.writerow([_fmt(row.get(c, 0.0)) for c in self.columns])
        self._fh.flush()

    def close(self) -> None:
        self._fh.close()

    def __enter__(self):
        return self

    def __exit__(self, *exc):
        self.close()


def _fmt(v) -> str:
    if isinstance(v, (int, np.integer)):
        return str(int(v))
    return repr(float(v))


def read_diagnostics(path: str | os.PathLike) -> dict[str, np.ndarray]:
    """diagnostics.csv as a dict of column arrays."""
    data = np.genfromtxt(path, delimiter=",", names=True, dtype=np.float64, ndmin=1)
    return {name: np.asarray(data[name]) for name in data.dtype.names}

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

__all__ = ["COLUMNS", "DiagnosticsWriter", "read_diagnostics", "keep_diagnostics_until"]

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
    """diagnostics.csv as a dict of column arrays (float64). A last line cut short (a run
    killed while writing it) is left out."""
    header, rows = _parse(Path(path).read_text().splitlines())
    table = np.array([[float(v) for v in r] for r in rows], dtype=np.float64).reshape(
        len(rows), len(header))
    return {name: table[:, k].copy() for k, name in enumerate(header)}


def _parse(lines: list[str], t_max: float = np.inf):
    """(header, rows as lists of numbers) of diagnostics.csv's lines: the rows up to the
    first that is incomplete or has t > t_max."""
    header = lines[0].split(",") if lines else list(COLUMNS)
    rows = []
    for line in lines[1:]:
        fields = line.split(",")
        if len(fields) != len(header):
            break
        try:
            # _fmt writes ints bare and floats with repr (a '.', an exponent, inf or nan)
            values = [float(v) if any(c in v for c in ".enN") else int(v) for v in fields]
        except ValueError:
            break
        if values[0] > t_max:
            break
        rows.append(values)
    return header, rows


def keep_diagnostics_until(path: str | os.PathLike, t: float) -> list[dict]:
    """Cut diagnostics.csv back to its rows with time <= t (a run resumed from its
    checkpoint at t writes the later ones again; a line cut short by a kill is dropped too),
    rewritten atomically; returns the kept rows as dicts (ints for integer fields). A missing
    file becomes one with only the header."""
    from hybrid.io.atomic import atomic_write_text

    path = Path(path)
    lines = path.read_text().splitlines() if path.exists() else []
    header, rows = _parse(lines, t)
    atomic_write_text(path, "\n".join([",".join(header)] + lines[1:1 + len(rows)]) + "\n")
    return [dict(zip(header, r)) for r in rows]

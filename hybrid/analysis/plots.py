"""Figures of runs' time series (``hybrid plot``), in the layout of the thesis's results
(Seitanakis 2019, ch. 4), from the run directories' diagnostics.csv (DESIGN.md).

* ``energy``: U, W, T, E and E - E_fb,cum against t (thesis Figs. 4.1-4.2: the panels top to
  bottom; the last one, the energy the ledgers say is conserved, is ours; with a sink it is
  E + E_acc,cum - E_fb,cum, hybrid.analysis.diagnostics.conserved_energy);
* ``n_fb``: the number of particles the feedback heats (Fig. 4.3);
* ``rates``: log Mdot_B, Mdot_Edd, Mdot_BH in g/s and log Edot_fb in L_unit (Figs. 4.4-4.5),
  one column per run as the thesis's panels;
* ``orbit``: the BH-remnant separation sep_core against t, and the BH's and the remnant's
  tracks in the orbital (x, y) plane;
* ``bound``: the gas bound to the BH, to the remnant and unbound (and swallowed by a sink),
  as fractions of the initial gas mass (hybrid.analysis.bound).

Several runs overlay in one figure (``labels`` name them). Each function returns a
matplotlib Figure, or None when no run has the quantity (a run without accretion has no
rates); figures are made with matplotlib's object API, not pyplot, so nothing depends on a
display or on global state. The column-density maps are in hybrid.analysis.maps.
"""
from __future__ import annotations

from dataclasses import dataclass
from pathlib import Path

import numpy as np

from hybrid.analysis.diagnostics import conserved_energy

__all__ = ["RunData", "load_run", "remnant_alive", "TIME_SERIES", "energy_figure", "nfb_figure",
           "rates_figure", "orbit_figure", "bound_figure", "save_figure"]


@dataclass
class RunData:
    """A run directory's diagnostics (code units) with what its figures need."""

    path: Path
    label: str
    diag: dict
    scene: object              # hybrid.scene.Scene, the run's resolved scene
    units: object              # hybrid.units.UnitSystem of the run

    def has(self, column: str) -> bool:
        """Whether the run wrote ``column`` with a value other than 0 somewhere."""
        return column in self.diag and bool(np.any(self.diag[column] != 0.0))


def load_run(path: str | Path, label: str | None = None) -> RunData:
    """Read a run directory (ValueError if it is none, or has no diagnostics rows yet)."""
    from hybrid.io.diagnostics import read_diagnostics
    from hybrid.scene import Scene
    from hybrid.units import get_units

    path = Path(path)
    if not (path / "scene.toml").is_file():
        raise ValueError(f"{path}: not a run directory (no scene.toml)")
    diag_path = path / "diagnostics.csv"
    diag = read_diagnostics(diag_path) if diag_path.is_file() else {}
    if not diag or diag["t"].size == 0:
        raise ValueError(f"{path}: no diagnostics rows yet")
    scene = Scene.from_toml(path / "scene.toml")
    return RunData(path=path, label=label or scene.run.name, diag=diag, scene=scene,
                   units=get_units(scene.units.constants))


def _figure(nrows: int, ncols: int = 1, *, width: float = 7.0, height: float = 2.0,
            sharex: bool = True):
    from matplotlib.figure import Figure

    fig = Figure(figsize=(width * ncols if ncols > 1 else width, height * nrows),
                 layout="constrained")
    axes = fig.subplots(nrows, ncols, sharex=sharex, squeeze=False)
    return fig, axes


def _legend(ax, runs) -> None:
    if len(runs) > 1:
        ax.legend(fontsize="small")


def energy_figure(runs: list[RunData]):
    """U, W, T, E and the conserved energy against t (thesis Figs. 4.1-4.2)."""
    sink = any(r.has("e_acc_cum") for r in runs)
    last = ("E + E_acc,cum − E_fb,cum" if sink else "E − E_fb,cum") + r" [$E_{\rm unit}$]"
    panels = (("e_int", r"U [$E_{\rm unit}$]"), ("e_pot", r"W [$E_{\rm unit}$]"),
              ("e_kin", r"T [$E_{\rm unit}$]"), ("e_tot", r"E [$E_{\rm unit}$]"),
              (None, last))
    fig, axes = _figure(len(panels), height=1.7)
    for ax, (col, ylabel) in zip(axes[:, 0], panels):
        for r in runs:
            y = conserved_energy(r.diag) if col is None else r.diag[col]
            ax.plot(r.diag["t"], y, lw=1, label=r.label)
        ax.set_ylabel(ylabel, fontsize="small")
    axes[-1, 0].set_xlabel(r"t [$t_{\rm unit}$]")
    _legend(axes[0, 0], runs)
    return fig


def nfb_figure(runs: list[RunData]):
    """The number of particles the feedback heats against t (thesis Fig. 4.3); None when no
    run heats any."""
    runs = [r for r in runs if r.has("n_fb")]
    if not runs:
        return None
    fig, axes = _figure(1, height=3.0)
    ax = axes[0, 0]
    for r in runs:
        ax.plot(r.diag["t"], r.diag["n_fb"], lw=1, label=r.label)
    ax.set_xlabel(r"t [$t_{\rm unit}$]")
    ax.set_ylabel(r"$n_{\rm fb}$ (particles heated)")
    _legend(ax, runs)
    return fig


def _log(y: np.ndarray) -> np.ndarray:
    """log10 of the positive values, NaN (a gap in the line) elsewhere: a rate of 0 (the BH
    in no kernel) has no logarithm."""
    out = np.full(y.shape, np.nan)
    pos = y > 0.0
    out[pos] = np.log10(y[pos])
    return out


def rates_figure(runs: list[RunData]):
    """log Mdot_B, Mdot_Edd, Mdot_BH [g/s] and log Edot_fb [L_unit] against t, one column per
    run (thesis Figs. 4.4-4.5); None when no run accretes."""
    runs = [r for r in runs if r.has("mdot_edd") or r.has("mdot_bondi")]
    if not runs:
        return None
    fig, axes = _figure(2, len(runs), width=4.5, height=2.6)
    for k, r in enumerate(runs):
        t, d = r.diag["t"], r.diag
        g_per_s = r.units.mass_rate_g_per_s
        top, bottom = axes[0, k], axes[1, k]
        # colours of the thesis's figures: Mdot_B blue, Mdot_Edd red
        top.plot(t, _log(d["mdot_bondi"] * g_per_s), lw=1, color="tab:blue",
                 label=r"$\dot M_{\rm B}$")
        top.plot(t, _log(d["mdot_edd"] * g_per_s), lw=1, color="tab:red",
                 label=r"$\dot M_{\rm Edd}$")
        top.plot(t, _log(d["mdot_bh"] * g_per_s), lw=1, color="k", ls="--",
                 label=r"$\dot M_{\rm BH}$")
        top.set_title(r.label, fontsize="medium")
        bottom.plot(t, _log(d["edot_fb"]), lw=1, color="tab:green")
        bottom.set_xlabel(r"t [$t_{\rm unit}$]")
        if k == 0:
            top.set_ylabel(r"log $\dot M$ [g s$^{-1}$]")
            bottom.set_ylabel(r"log $\dot E_{\rm fb}$ [$L_{\rm unit}$]")
            top.legend(fontsize="small")
    return fig


# the smallest remnant the figures follow, as a fraction of the initial gas mass
REMNANT_MIN = 0.01


def remnant_alive(d: dict) -> np.ndarray:
    """Per diagnostics row, whether there is a remnant to follow: at least REMNANT_MIN of the
    gas bound to it (hybrid.analysis.bound), or a point-mass star (no gas classified). Once
    the star is torn apart, sep_core and rem_x.. trace whichever debris is densest, and below
    REMNANT_MIN a "remnant" is a few dozen particles whose centre jumps between fragments."""
    cols = ("m_bound_bh", "m_bound_star", "m_unbound")
    if not all(c in d for c in cols) or not np.any(d["m_bound_star"] != 0.0):
        return np.ones(d["t"].size, bool)
    m0 = sum(d[c][0] for c in cols)
    return d["m_bound_star"] >= REMNANT_MIN * m0


def orbit_figure(runs: list[RunData]):
    """The BH-remnant separation against t, and the tracks of the BH (solid) and of the
    remnant (dashed) in the (x, y) plane, while there is a remnant (at least REMNANT_MIN of
    the gas bound to it, or a point-mass star); None when no run has a BH."""
    runs = [r for r in runs if r.has("sep_core")]
    if not runs:
        return None
    from matplotlib.figure import Figure

    fig = Figure(figsize=(11.0, 4.5), layout="constrained")
    sep, track = fig.subplots(1, 2, gridspec_kw={"width_ratios": [1.3, 1.0]})
    for r in runs:
        d = r.diag
        gone = ~remnant_alive(d)
        line, = sep.plot(d["t"], np.where(gone, np.nan, d["sep_core"]), lw=1, label=r.label)
        track.plot(d["bh_x"], d["bh_y"], lw=1, color=line.get_color())
        track.plot(np.where(gone, np.nan, d["rem_x"]), np.where(gone, np.nan, d["rem_y"]),
                   lw=1, ls="--", color=line.get_color())
        track.plot(d["bh_x"][0], d["bh_y"][0], "o", ms=4, color=line.get_color())
    sep.set_yscale("log")
    sep.set_xlim(min(r.diag["t"][0] for r in runs), max(r.diag["t"][-1] for r in runs))
    sep.set_xlabel(r"t [$t_{\rm unit}$]")
    sep.set_ylabel(r"BH-remnant separation [$R_\odot$]")
    track.set_aspect("equal", adjustable="datalim")
    track.set_xlabel(r"x [$R_\odot$]")
    track.set_ylabel(r"y [$R_\odot$]")
    track.set_title("BH (solid, o at t = 0) and remnant (dashed)", fontsize="small")
    _legend(sep, runs)
    return fig


def bound_figure(runs: list[RunData]):
    """Gas bound to the BH, to the remnant, unbound (and swallowed by a sink) as fractions of
    the initial gas mass against t; None when no run classifies its gas (no BH, or no gas)."""
    cols = ("m_bound_bh", "m_bound_star", "m_unbound")
    runs = [r for r in runs if any(r.has(c) for c in cols)]
    if not runs:
        return None
    fig, axes = _figure(1, height=3.5)
    ax = axes[0, 0]
    styles = ("-", "--", ":", "-.")
    what = (("m_bound_bh", "bound to the BH", "tab:red"),
            ("m_bound_star", "bound to the remnant", "tab:blue"),
            ("m_unbound", "unbound", "tab:gray"),
            ("m_acc_cum", "swallowed by the sink", "k"))
    for k, r in enumerate(runs):
        d = r.diag
        m0 = sum(d[c][0] for c in cols) + (d["m_acc_cum"][0] if "m_acc_cum" in d else 0.0)
        for col, name, colour in what:
            if col == "m_acc_cum" and not r.has(col):
                continue
            label = name if len(runs) == 1 else f"{r.label}: {name}"
            ax.plot(d["t"], d[col] / m0, lw=1, color=colour, ls=styles[k % len(styles)],
                    label=label)
    ax.set_xlabel(r"t [$t_{\rm unit}$]")
    ax.set_ylabel("fraction of the gas mass")
    ax.set_ylim(-0.02, 1.02)
    ax.legend(fontsize="small")
    return fig


# name -> figure function, in the order ``hybrid plot`` writes them
TIME_SERIES = {"energy": energy_figure, "n_fb": nfb_figure, "rates": rates_figure,
               "orbit": orbit_figure, "bound": bound_figure}


def save_figure(fig, path: str | Path, dpi: int = 120) -> Path:
    """Write ``fig`` as PNG atomically (hybrid.io.atomic)."""
    from hybrid.io.atomic import atomic_path

    path = Path(path)
    with atomic_path(path) as tmp:
        fig.savefig(tmp, format="png", dpi=dpi)
    return path

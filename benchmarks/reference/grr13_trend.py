"""The published partial-disruption trend of n = 3 polytropes for docs/sweeps.md's outcome map:
data/trends/guillochon2013_gamma43.csv from Guillochon & Ramirez-Ruiz (2013)'s own simulations.

    python benchmarks/reference/grr13_trend.py MOSFIT_REPO [--out data/trends/guillochon2013_gamma43.csv]

MOSFIT_REPO is a checkout (or a bare clone: the files are read with ``git show HEAD:``) of
MOSFiT (Guillochon et al. 2018, ApJS 236, 6; https://github.com/guillochon/MOSFiT, MIT
licence). Its mosfit/models/tde/data/4-3/<beta>.dat hold, for each impact parameter beta of
the GRR13 FLASH runs with gamma = 4/3 (M* = 1 Msun, M_BH = 1e6 Msun), the debris's mass per
unit specific orbital energy dM/de against e, in cgs (two rows: e, then dM/de; "converted
from the dmdts on James Guillochon's blog", the authors' published fallback rates;
mosfit/models/tde/data/info.txt). Only the bound debris (e < 0) is tabulated, so the CSV
gives m_bound / M* = int dM/de de over the table, in units of M* (trapezoids; 1 Msun =
1.98847e33 g, astropy's IAU 2015 value).

The star's total mass loss is close to twice that: the debris's energy spread is symmetric
about e = 0 to first order in the star's size over the periastron (the frozen-in picture of
the spread, GRR13's introduction), so
docs/sweeps.md plots 2 m_bound / M* as the trend, capped at 1. Where the star is fully
disrupted (beta >= 1.9 in these runs) twice the table's mass is 0.98-1.04 M*: the
approximation's error is a few per cent there.
"""
from __future__ import annotations

import argparse
import io
import subprocess
from pathlib import Path

import numpy as np

ROOT = Path(__file__).resolve().parents[2]
MSUN_G = 1.98847e33
DATA = "mosfit/models/tde/data/4-3"


def read_tables(repo: Path) -> dict[float, tuple[np.ndarray, np.ndarray]]:
    """{beta: (e [erg/g], dM/de [g per erg/g])} of the gamma = 4/3 tables at the repo's HEAD."""
    names = subprocess.run(["git", "-C", str(repo), "ls-tree", "--name-only", "HEAD", DATA + "/"],
                           check=True, capture_output=True, text=True).stdout.split()
    out = {}
    for name in names:
        if not name.endswith(".dat"):
            continue
        text = subprocess.run(["git", "-C", str(repo), "show", f"HEAD:{name}"], check=True,
                              capture_output=True, text=True).stdout
        e, dmde = np.loadtxt(io.StringIO(text))
        out[float(Path(name).stem)] = (e, dmde)
    return dict(sorted(out.items()))


def main():
    ap = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    ap.add_argument("repo", type=Path)
    ap.add_argument("--out", type=Path, default=ROOT / "data" / "trends" /
                    "guillochon2013_gamma43.csv")
    a = ap.parse_args()
    commit = subprocess.run(["git", "-C", str(a.repo), "rev-parse", "HEAD"], check=True,
                            capture_output=True, text=True).stdout.strip()
    lines = ["# Guillochon & Ramirez-Ruiz 2013, ApJ 767, 25: n = 3 polytropes (gamma = 4/3),",
             "# M* = 1 Msun, M_BH = 1e6 Msun. m_bound_frac = bound debris mass / M*, the",
             "# integral of dM/de over e < 0 of the tables mosfit/models/tde/data/4-3/*.dat of",
             f"# MOSFiT (Guillochon et al. 2018, ApJS 236, 6; MIT licence) at commit {commit}.",
             "# The total mass lost is ~2 m_bound_frac (capped at 1).",
             "# Made by: python benchmarks/reference/grr13_trend.py MOSFIT_REPO",
             "beta,m_bound_frac"]
    for beta, (e, dmde) in read_tables(a.repo).items():
        bound = e < 0
        lines.append(f"{beta:.3f},{np.trapezoid(dmde[bound], e[bound]) / MSUN_G:.5f}")
    a.out.parent.mkdir(parents=True, exist_ok=True)
    tmp = a.out.with_suffix(".tmp")
    tmp.write_text("\n".join(lines) + "\n")
    tmp.replace(a.out)
    print(f"wrote {a.out} ({len(lines) - 7} impact parameters)")


if __name__ == "__main__":
    main()

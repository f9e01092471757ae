"""Stellar profiles in code units (G = 1, Msun, Rsun): radius, enclosed mass, density,
pressure and mean molecular weight on a radial grid from the centre to the surface.

Sources:
* polytrope of index n (Lane-Emden, hybrid.analytic.lane_emden) scaled to (M, R);
* StarSmasher / TWIN column tables (thesis sec. 3.1; ``*.muse_s2mm``): whitespace columns
  m [g], r [cm], P [dyn cm^-2], rho [g cm^-3], X, Y, further abundances;
* MESA ``profile*.data`` files: 5 header lines, then named columns (mass [Msun], radius or
  logR [Rsun], rho or logRho, pressure or logP [cgs], x_mass_fraction_H / h1,
  y_mass_fraction_He / he4 or mu), surface first.

mu comes from the composition assuming full ionisation, 1/mu = 2X + 3Y/4 + Z/2
(Kippenhahn & Weigert eq. 13.6), when the file has no mu column.
"""
from __future__ import annotations

import hashlib
from dataclasses import dataclass
from pathlib import Path

import numpy as np

from hybrid.analytic.lane_emden import lane_emden

__all__ = ["Profile", "polytrope_profile", "read_twin", "read_mesa", "load_profile",
           "ProfileError"]


class ProfileError(ValueError):
    """A profile file cannot be read or is not a star."""


@dataclass(frozen=True)
class Profile:
    r: np.ndarray          # radius, increasing, r[0] = 0
    m: np.ndarray          # enclosed mass, increasing
    rho: np.ndarray        # density
    pressure: np.ndarray   # pressure
    mu: np.ndarray         # mean molecular weight
    source: str            # what it is, for logs and the relaxed-star cache key

    @property
    def mass(self) -> float:
        return float(self.m[-1])

    @property
    def radius(self) -> float:
        return float(self.r[-1])

    def radius_enclosing(self, fraction) -> np.ndarray:
        """r with m(r) = fraction * M (linear in m between grid points)."""
        return np.interp(np.asarray(fraction) * self.mass, self.m, self.r)

    def at(self, r):
        """(rho, P, mu) at radii r (linear interpolation; the surface values beyond R)."""
        r = np.asarray(r)
        return (np.interp(r, self.r, self.rho), np.interp(r, self.r, self.pressure),
                np.interp(r, self.r, self.mu))

    def digest(self) -> str:
        """A hash of the tabulated data (part of the relaxed-star cache key)."""
        h = hashlib.sha256()
        for a in (self.r, self.m, self.rho, self.pressure, self.mu):
            h.update(np.ascontiguousarray(a, np.float64).tobytes())
        return h.hexdigest()[:16]


def _mu_from_xy(x, y):
    z = np.clip(1.0 - x - y, 0.0, 1.0)
    return 1.0 / (2.0 * x + 0.75 * y + 0.5 * z)


def polytrope_profile(n: float, mass: float, radius: float, mu: float = 0.62,
                      n_points: int = 2000) -> Profile:
    """Polytrope of index n with mass M and radius R (code units):
    r = R xi / xi_1, rho = rho_c theta^n, rho_c = M xi_1^3 / (4 pi R^3 (-xi_1^2 theta_1')),
    P = 4 pi G rho_c^2 (R/xi_1)^2 theta^(n+1) / (n+1), m = -4 pi rho_c (R/xi_1)^3 xi^2 theta'."""
    xi, th, dth, xi1 = lane_emden(n, n_points)
    alpha = radius / xi1
    rho_c = mass / (4.0 * np.pi * alpha**3 * (-xi1**2 * dth[-1]))
    r = alpha * xi
    rho = rho_c * th**n
    p = 4.0 * np.pi * rho_c**2 * alpha**2 * th**(n + 1) / (n + 1)
    m = -4.0 * np.pi * rho_c * alpha**3 * xi**2 * dth
    m[0] = 0.0
    m[-1] = mass  # the series and the integration agree to ~1e-10; make it exact
    return Profile(r, m, rho, p, np.full_like(r, mu), f"polytrope n={n:g}")


def _finish(r, m, rho, p, mu, source):
    order = np.argsort(r)
    r, m, rho, p, mu = (np.asarray(a, float)[order] for a in (r, m, rho, p, mu))
    keep = np.concatenate([[True], np.diff(r) > 0])
    r, m, rho, p, mu = r[keep], m[keep], rho[keep], p[keep], mu[keep]
    if r[0] > 0:  # the table starts off-centre: add the centre with the innermost values
        r, m = np.concatenate([[0.0], r]), np.concatenate([[0.0], m])
        rho, p, mu = (np.concatenate([[a[0]], a]) for a in (rho, p, mu))
    if np.any(np.diff(m) < 0) or np.any(rho <= 0) or np.any(p <= 0):
        raise ProfileError(f"{source}: enclosed mass must grow outwards and rho, P be > 0")
    return Profile(r, m, rho, p, mu, source)


def read_twin(path, units) -> Profile:
    """StarSmasher / TWIN table (m [g], r [cm], P, rho [cgs], X, Y, ...) -> code units."""
    path = Path(path)
    try:
        d = np.loadtxt(path)
    except (OSError, ValueError) as exc:
        raise ProfileError(f"{path}: not a StarSmasher/TWIN column table ({exc})") from None
    if d.ndim != 2 or d.shape[1] < 4:
        raise ProfileError(f"{path}: need at least the columns m, r, P, rho")
    m = d[:, 0] / units.msun_g
    r = d[:, 1] / units.rsun_cm
    p = d[:, 2] / units.pressure_dyn_per_cm2
    rho = d[:, 3] / units.density_g_per_cm3
    mu = _mu_from_xy(d[:, 4], d[:, 5]) if d.shape[1] >= 6 else np.full(len(m), 0.62)
    return _finish(r, m, rho, p, mu, f"twin:{path.name}")


def read_mesa(path, units) -> Profile:
    """MESA profile file -> code units."""
    path = Path(path)
    try:
        lines = path.read_text().splitlines()
        names = lines[5].split()
        d = np.loadtxt(path, skiprows=6, ndmin=2)
    except (OSError, ValueError, IndexError) as exc:
        raise ProfileError(f"{path}: not a MESA profile ({exc})") from None
    col = {n: d[:, k] for k, n in enumerate(names)}

    def pick(*keys, log=None):
        for k in keys:
            if k in col:
                return col[k]
        if log is not None and log in col:
            return 10.0 ** col[log]
        raise ProfileError(f"{path}: MESA profile lacks a {' / '.join(keys)} column")

    m = pick("mass")
    r = pick("radius", log="logR")
    rho = pick("rho", log="logRho") / units.density_g_per_cm3
    p = pick("pressure", log="logP") / units.pressure_dyn_per_cm2
    if "mu" in col:
        mu = col["mu"]
    else:
        mu = _mu_from_xy(pick("x_mass_fraction_H", "h1"), pick("y_mass_fraction_He", "he4"))
    m = m * (1.98847e33 / units.msun_g)  # MESA's Msun
    r = r * (6.957e10 / units.rsun_cm)   # MESA's Rsun
    return _finish(r, m, rho, p, mu, f"mesa:{path.name}")


def _is_mesa(path: Path) -> bool:
    try:
        first = path.read_text().splitlines()[0].split()
    except (OSError, IndexError, UnicodeDecodeError):   # read_twin says what is wrong
        return False
    try:
        [float(x) for x in first]
        return False
    except ValueError:
        return True


def load_profile(star, path, units) -> Profile:
    """The profile of a [star] section: a polytrope (path None) or a MESA / TWIN file."""
    if path is None:
        return polytrope_profile(star.polytrope_n, star.mass, star.radius, star.mu)
    path = Path(path)
    return read_mesa(path, units) if _is_mesa(path) else read_twin(path, units)

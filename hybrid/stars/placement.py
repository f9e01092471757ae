"""Equal-mass particle placement by stretch mapping (Herant 1994; Price et al. 2018, Phantom
sec. 3.3): a close-packed lattice cut to the unit sphere is mapped radially so that the
particle at uniform-sphere mass fraction q = (r0 / R0)^3 lands at the radius enclosing q M of
the target profile. Equal masses make the outermost particles reach the surface layers: the
radius enclosing 99% of the particle mass follows the profile's (StarSmasher's placement at
N = 3000 stops at 2.69 of 3.82 Rsun).
"""
from __future__ import annotations

import numpy as np

__all__ = ["uniform_map", "hcp_ball", "hcp_block", "stretch_map"]


def hcp_ball(n: int) -> np.ndarray:
    """The n points of a hexagonal close-packed lattice nearest its centre, scaled so the
    ball they fill has radius 1 (positions (n, 3), centre of mass at the origin)."""
    if n < 1:
        raise ValueError("need at least one particle")
    # close packing fills 0.7405 of space with spheres of radius 1 (spacing 2)
    k = int(np.ceil((n / 0.7405) ** (1 / 3) / 2)) + 2
    idx = np.arange(-k, k + 1)
    pts = 2.0 * _hcp_points(idx, idx, idx)
    pts -= pts.mean(axis=0)  # lattice centroid, not a lattice point: no particle at r = 0
    r = np.linalg.norm(pts, axis=1)
    order = np.lexsort((pts[:, 2], pts[:, 1], pts[:, 0], np.round(r, 9)))[:n]
    pts = pts[order]
    pts -= pts.mean(axis=0)
    # the ball holding n lattice cells (volume 8 / sqrt(2) each at spacing 2) has radius 1,
    # so r0^3 is each point's uniform-ball mass fraction
    return pts / (3.0 * n * 8.0 / np.sqrt(2.0) / (4.0 * np.pi)) ** (1 / 3)


def _hcp_points(i, j, l):
    """Hexagonal close packing with unit nearest-neighbour spacing on the index grid i x j x l:
    rows along x, rows offset by half a spacing in the plane, ABAB layers along z."""
    i, j, l = (a.ravel() for a in np.meshgrid(i, j, l, indexing="ij"))
    x = i + 0.5 * ((j + l) % 2)
    y = 0.5 * np.sqrt(3.0) * (j + (l % 2) / 3.0)
    z = np.sqrt(6.0) / 3.0 * l
    return np.stack([x, y, z], axis=1)


def hcp_block(ni: int, nj: int, nl: int, spacing: float) -> tuple[np.ndarray, np.ndarray]:
    """A periodic block of hexagonal close packing: ni points along x (nearest-neighbour
    spacing ``spacing``), nj rows in y and nl layers in z (both even, so the block tiles
    periodically). Returns (points, edge lengths), points in [0, edge) on each axis.

    Close packing along x keeps SPH sums accurate when a planar flow stretches the block
    along x: the offset rows fill in between the particles of a row. A cubic lattice
    stretched 2x along one axis overestimates the density by 2.4% and underestimates the
    pressure force along it by 17% (Wendland C4, 128 neighbours); this block, 0.2% and <1%.
    """
    if nj % 2 or nl % 2:
        raise ValueError("hcp_block needs even nj and nl to tile periodically")
    pts = _hcp_points(np.arange(ni), np.arange(nj), np.arange(nl))
    edges = np.array([ni, 0.5 * np.sqrt(3.0) * nj, np.sqrt(6.0) / 3.0 * nl])
    # centre each row, layer and column in its cell so the block tiles with its images
    pts = pts + np.array([0.25, np.sqrt(3.0) / 12.0, np.sqrt(6.0) / 6.0])
    return pts * spacing, edges * spacing


def stretch_map(unit_ball: np.ndarray, profile) -> np.ndarray:
    """Map points of the unit ball onto the profile: r0 -> r with m(r) = r0^3 M."""
    r0 = np.linalg.norm(unit_ball, axis=1)
    # the outermost particles sit half a particle mass inside the surface (where rho > 0)
    q = np.clip(r0**3, 0.0, 1.0 - 0.5 / len(r0))
    r = profile.radius_enclosing(q)
    scale = np.where(r0 > 0, r / np.where(r0 > 0, r0, 1.0), 0.0)
    return unit_ball * scale[:, None]


def uniform_map(unit_ball: np.ndarray, profile) -> tuple[np.ndarray, np.ndarray]:
    """The unit ball's points scaled to the profile's radius, unstretched (uniform number
    density), with masses proportional to the profile's density at each point and summing
    to its mass (StarSmasher's equalmass = 0: m_i ~ rho^(1 - equalmass)). The outermost
    points sit no further out than stretch_map puts them, where rho > 0. Returns (pos, mass)."""
    r0 = np.linalg.norm(unit_ball, axis=1)
    n = len(r0)
    q = np.clip(r0**3, 0.0, 1.0 - 0.5 / n)
    r = profile.radius * np.cbrt(q)
    scale = np.where(r0 > 0, r / np.where(r0 > 0, r0, 1.0), 0.0)
    pos = unit_ball * scale[:, None]
    rho = profile.at(r)[0]
    return pos, rho * (profile.mass / rho.sum())

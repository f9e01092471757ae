"""Equal-mass particle placement by stretch mapping (Herant 1994; Price et al. 2018, Phantom
sec. 3.3): a close-packed lattice cut to the unit sphere is mapped radially so that the
particle at uniform-sphere mass fraction q = (r0 / R0)^3 lands at the radius enclosing q M of
the target profile. Equal masses make the outermost particles reach the surface layers: the
radius enclosing 99% of the particle mass follows the profile's (StarSmasher's placement at
N = 3000 stops at 2.69 of 3.82 Rsun).
"""
from __future__ import annotations

import numpy as np

__all__ = ["hcp_ball", "stretch_map"]


def hcp_ball(n: int) -> np.ndarray:
    """The n points of a hexagonal close-packed lattice nearest its centre, scaled so the
    ball they fill has radius 1 (positions (n, 3), centre of mass at the origin)."""
    if n < 1:
        raise ValueError("need at least one particle")
    # close packing fills 0.7405 of space with spheres of radius 1 (spacing 2)
    k = int(np.ceil((n / 0.7405) ** (1 / 3) / 2)) + 2
    i, j, l = np.meshgrid(np.arange(-k, k + 1), np.arange(-k, k + 1), np.arange(-k, k + 1),
                          indexing="ij")
    i, j, l = i.ravel(), j.ravel(), l.ravel()
    x = 2.0 * i + ((j + l) % 2)
    y = np.sqrt(3.0) * (j + (l % 2) / 3.0)
    z = 2.0 * np.sqrt(6.0) / 3.0 * l
    pts = np.stack([x, y, z], axis=1)
    pts -= pts.mean(axis=0)  # lattice centroid, not a lattice point: no particle at r = 0
    r = np.linalg.norm(pts, axis=1)
    order = np.lexsort((pts[:, 2], pts[:, 1], pts[:, 0], np.round(r, 9)))[:n]
    pts = pts[order]
    pts -= pts.mean(axis=0)
    # the ball holding n lattice cells (volume 8 / sqrt(2) each at spacing 2) has radius 1,
    # so r0^3 is each point's uniform-ball mass fraction
    return pts / (3.0 * n * 8.0 / np.sqrt(2.0) / (4.0 * np.pi)) ** (1 / 3)


def stretch_map(unit_ball: np.ndarray, profile) -> np.ndarray:
    """Map points of the unit ball onto the profile: r0 -> r with m(r) = r0^3 M."""
    r0 = np.linalg.norm(unit_ball, axis=1)
    # the outermost particles sit half a particle mass inside the surface (where rho > 0)
    q = np.clip(r0**3, 0.0, 1.0 - 0.5 / len(r0))
    r = profile.radius_enclosing(q)
    scale = np.where(r0 > 0, r / np.where(r0 > 0, r0, 1.0), 0.0)
    return unit_ball * scale[:, None]

"""Two-body orbit set-up and analytic helpers (code units, G = 1).

The relative orbit of a star about a black hole is fixed by the periastron q, either the
semimajor axis a (a > q: ellipse; a < 0: hyperbola) or the eccentricity e (e < 1, e = 1, e > 1),
and the start separation r0 on the incoming branch. Conic: r = p / (1 + e cos f) with
semi-latus rectum p = q (1 + e) (Murray & Dermott 1999, sec. 2.4). The orbit lies in the x-y
plane, periastron on +x, the motion counter-clockwise (angular momentum along +z).

Analytic references used by tests and notebooks: time to periastron (Kepler's equation for
ellipses, Barker's equation for parabolas, the hyperbolic Kepler equation), periastron speed,
tidal radius r_t = R* (M_BH / M*)^(1/3) and penetration factor beta = r_t / q
(Hills 1975; Rees 1988).
"""
from __future__ import annotations

from dataclasses import dataclass
import math

import numpy as np

__all__ = ["TwoBodyOrbit", "eccentricity_from", "tidal_radius", "penetration_factor",
           "periastron_speed", "time_to_periastron", "orbital_period", "place_two_body"]


def eccentricity_from(periastron: float, semimajor_axis: float | None = None,
                      eccentricity: float | None = None) -> float:
    """e from q and a (e = 1 - q / a), or e itself when given."""
    if eccentricity is not None:
        return float(eccentricity)
    if semimajor_axis is None:
        raise ValueError("give semimajor_axis or eccentricity")
    return 1.0 - periastron / semimajor_axis


def tidal_radius(star_radius, star_mass, bh_mass):
    """r_t = R* (M_BH / M*)^(1/3) [Rsun]."""
    return star_radius * (np.asarray(bh_mass) / star_mass) ** (1.0 / 3.0)


def penetration_factor(periastron, star_radius, star_mass, bh_mass):
    """beta = r_t / q: > 1 means the periastron lies inside the tidal radius."""
    return tidal_radius(star_radius, star_mass, bh_mass) / np.asarray(periastron)


def periastron_speed(periastron, eccentricity, total_mass):
    """Relative speed at periastron, v_p = sqrt(G M (1 + e) / q) [code velocity]."""
    return np.sqrt(np.asarray(total_mass) * (1.0 + np.asarray(eccentricity))
                   / np.asarray(periastron))


def orbital_period(semimajor_axis, total_mass):
    """P = 2 pi sqrt(a^3 / (G M)) [t_unit] for a bound orbit."""
    return 2.0 * math.pi * math.sqrt(semimajor_axis**3 / total_mass)


def _true_anomaly_at(r: float, q: float, e: float) -> float:
    """True anomaly f <= 0 on the incoming branch where the separation is r."""
    if e == 0.0:
        return 0.0
    p = q * (1.0 + e)
    cosf = (p / r - 1.0) / e
    return -math.acos(min(1.0, max(-1.0, cosf)))


def time_to_periastron(separation: float, periastron: float, eccentricity: float,
                       total_mass: float) -> float:
    """Time from separation r0 on the incoming branch to periastron [t_unit].

    Ellipse: tan(E/2) = sqrt((1-e)/(1+e)) tan(f/2), M = E - e sin E, t = -M / n;
    parabola (Barker): t = -sqrt(p^3/GM)/2 (D + D^3/3), D = tan(f/2);
    hyperbola: tanh(F/2) = sqrt((e-1)/(e+1)) tan(f/2), M = e sinh F - F.
    """
    q, e, mu = periastron, eccentricity, total_mass
    f = _true_anomaly_at(separation, q, e)
    if abs(e - 1.0) < 1e-12:
        p = 2.0 * q
        d = math.tan(0.5 * f)
        return -0.5 * math.sqrt(p**3 / mu) * (d + d**3 / 3.0)
    if e < 1.0:
        a = q / (1.0 - e)
        ecc_anom = 2.0 * math.atan(math.sqrt((1.0 - e) / (1.0 + e)) * math.tan(0.5 * f))
        mean_anom = ecc_anom - e * math.sin(ecc_anom)
        return -mean_anom / math.sqrt(mu / a**3)
    a = q / (e - 1.0)  # |a|
    hyp_anom = 2.0 * math.atanh(math.sqrt((e - 1.0) / (e + 1.0)) * math.tan(0.5 * f))
    mean_anom = e * math.sinh(hyp_anom) - hyp_anom
    return -mean_anom / math.sqrt(mu / a**3)


@dataclass(frozen=True)
class TwoBodyOrbit:
    """The relative orbit of body 2 (star) about body 1 (BH), and its placement."""

    m1: float
    m2: float
    periastron: float
    eccentricity: float
    separation: float

    @classmethod
    def from_scene(cls, scene) -> "TwoBodyOrbit":
        o = scene.orbit
        e = eccentricity_from(o.periastron, o.semimajor_axis, o.eccentricity)
        return cls(scene.bh.mass, scene.star.mass, o.periastron, e, o.separation)

    @property
    def total_mass(self) -> float:
        return self.m1 + self.m2

    @property
    def semimajor_axis(self) -> float:
        """a (negative for hyperbolae, inf for the parabola)."""
        if abs(self.eccentricity - 1.0) < 1e-12:
            return math.inf
        return self.periastron / (1.0 - self.eccentricity)

    @property
    def period(self) -> float:
        return orbital_period(self.semimajor_axis, self.total_mass) if self.eccentricity < 1 \
            else math.inf

    @property
    def time_to_periastron(self) -> float:
        return time_to_periastron(self.separation, self.periastron, self.eccentricity,
                                  self.total_mass)

    @property
    def periastron_speed(self) -> float:
        return float(periastron_speed(self.periastron, self.eccentricity, self.total_mass))

    def relative_state(self) -> tuple[np.ndarray, np.ndarray]:
        """Position and velocity of body 2 relative to body 1 at the start, shapes (3,)."""
        q, e, mu, r0 = self.periastron, self.eccentricity, self.total_mass, self.separation
        p = q * (1.0 + e)
        f = _true_anomaly_at(r0, q, e)
        r = p / (1.0 + e * math.cos(f))  # equals r0 to rounding; keeps the state on the conic
        h = math.sqrt(mu / p)
        pos = np.array([r * math.cos(f), r * math.sin(f), 0.0])
        vel = np.array([-h * math.sin(f), h * (e + math.cos(f)), 0.0])
        return pos, vel

    def place(self) -> tuple[np.ndarray, np.ndarray]:
        """Positions and velocities of (body 1, body 2) in the centre-of-mass frame, (2, 3)."""
        return place_two_body(self.m1, self.m2, *self.relative_state())


def place_two_body(m1: float, m2: float, rel_pos, rel_vel):
    """Split a relative state (2 about 1) into centre-of-mass positions/velocities, (2, 3)."""
    mt = m1 + m2
    rel_pos, rel_vel = np.asarray(rel_pos, float), np.asarray(rel_vel, float)
    pos = np.stack([-m2 / mt * rel_pos, m1 / mt * rel_pos])
    vel = np.stack([-m2 / mt * rel_vel, m1 / mt * rel_vel])
    return pos, vel

"""Initial conditions: from a resolved scene to gas arrays and point masses.

``initial.kind`` picks the set-up (hybrid.scene.INITIAL_KINDS lists them): "encounter" (BH +
star on the orbit of [orbit]), "star" (an isolated star), and the test boxes of the SPH
validation suite ("sod", "sedov", "evrard", "wave").
Each builder returns ``(gas, point_masses, box[, info])``: a :class:`hybrid.state.GasState`
or None, a dict of point-mass arrays (``masses, positions, velocities, kinds, softenings``) or
None, the periodic box (3,) (0 along open axes), and optionally a dict about the set-up (the
star's relaxation); ``build_initial`` always returns the four.
"""
from __future__ import annotations

import numpy as np

from hybrid.orbit import TwoBodyOrbit
from hybrid.state import GasState
from hybrid.scene import INITIAL_KINDS, EOSParams, Scene, SceneError
from hybrid.stars.placement import hcp_block

__all__ = ["build_initial"]


def _points(masses, pos, vel, kinds, soft):
    return {"masses": np.asarray(masses, float), "positions": np.asarray(pos, float),
            "velocities": np.asarray(vel, float), "kinds": list(kinds),
            "softenings": np.asarray(soft, float)}


def build_initial(scene: Scene):
    """Gas state and point masses at t = 0 for a scene."""
    kind = scene.initial.kind
    out = _BUILDERS[kind](scene)
    return out if len(out) == 4 else (*out, {})


def _encounter(scene: Scene):
    """The BH and the star on the two-body orbit of [orbit] (hybrid.orbit.TwoBodyOrbit),
    in the centre-of-mass frame. A point-mass star is a second REBOUND particle; an SPH star
    is built and relaxed in isolation (hybrid.stars.build, cached) and then moved, as a
    whole, onto the star's orbit position and velocity."""
    orbit = TwoBodyOrbit.from_scene(scene)
    pos, vel = orbit.place()  # row 0: BH, row 1: star centre of mass
    if scene.star.point_mass:
        pts = _points([scene.bh.mass, scene.star.mass], pos, vel, ["bh", "star"],
                      [scene.bh.softening, 0.0])
        return None, pts, np.zeros(3)
    gas, core, _, info = _star(scene)
    gas.pos += pos[1]
    gas.vel += vel[1]
    st = scene.star
    if core is None:
        pts = _points([scene.bh.mass], pos[:1], vel[:1], ["bh"], [scene.bh.softening])
    else:  # the star's core rides at its centre of mass
        pts = _points([scene.bh.mass, st.core_mass], pos, vel, ["bh", "core"],
                      [scene.bh.softening, st.core_softening])
    return gas, pts, np.zeros(3), info


def _lattice(nx, ny, nz, dx, x0):
    """Cubic lattice of nx * ny * nz points spaced dx, corner cell centred at x0 + dx/2."""
    i, j, k = np.meshgrid(np.arange(nx), np.arange(ny), np.arange(nz), indexing="ij")
    pts = np.stack([i.ravel(), j.ravel(), k.ravel()], axis=1) + 0.5
    return pts * dx + np.asarray(x0, dtype=float)


def _sod(scene: Scene):
    """Sod (1978) shock tube in 3D: rho 1 | 0.125, P 1 | 0.1, at rest, interface at x = 0.

    Periodic box x in [-1, 1). Both states are hexagonal close packed with rows along the
    tube (``initial.resolution`` particles per unit length along x on the left), the right
    block twice as coarse, so particle masses are equal and the cross-sections match. A cubic
    lattice here left an 8% density error on the rarefied plateau at every resolution: the
    rarefaction stretches the gas 2x along x only, and a cubic lattice stretched that way
    biases the SPH density and pressure force (see hybrid.stars.placement.hcp_block). The
    second interface at x = +-1 sends its waves into |x| > 0.6 by t = 0.2, leaving
    -0.4 < x < 0.4 clean.
    """
    res = scene.initial.resolution
    if res % 2:
        raise SceneError("initial.resolution", f"the Sod tube needs an even resolution, got {res}")
    gamma = (scene.eos or EOSParams()).gamma
    a = 1.0 / res
    # 16 rows and layers across: the right state's kernel radius (2h ~ 5.6 left spacings at
    # 128 neighbours) stays below half the periodic width (6.5)
    left, edges = hcp_block(res, 16, 16, a)
    right, _ = hcp_block(res // 2, 8, 8, 2.0 * a)
    width = edges[1:]
    shift = np.array([0.0, -0.5 * width[0], -0.5 * width[1]])
    left += shift + np.array([-1.0, 0.0, 0.0])
    right += shift
    pos = np.concatenate([left, right])
    n_l = len(left)
    is_left = np.arange(len(pos)) < n_l
    rho = np.where(is_left, 1.0, 0.125)
    p = np.where(is_left, 1.0, 0.1)
    m = 1.0 * width[0] * width[1] / n_l
    h = 1.2 * (m / rho) ** (1 / 3)
    gas = GasState(pos=pos, vel=np.zeros_like(pos), mass=np.full(len(pos), m),
                   u=p / ((gamma - 1) * rho), h=h, rho=rho)
    return gas, None, np.array([2.0, width[0], width[1]])


def _wave(scene: Scene):
    """Smooth test: a standing sound wave, rho = 1 + A sin(2 pi x) (A = initial.amplitude),
    adiabatic (P = rho^gamma / gamma, so c_s = 1 in the mean), in a periodic box x in [-0.5,
    0.5) with 8 spacings across; particles displaced to the density (Lagrangian map)."""
    res = scene.initial.resolution
    gamma = (scene.eos or EOSParams()).gamma
    amp = scene.initial.amplitude
    dx = 1.0 / res
    width = 8 * dx
    pos = _lattice(res, 8, 8, dx, (-0.5, -0.5 * width, -0.5 * width))
    # x0 -> x with dx/dx0 = 1 / rho(x): first-order Lagrangian displacement
    k = 2 * np.pi
    pos[:, 0] += amp / k * np.cos(k * pos[:, 0])
    rho = 1.0 + amp * np.sin(k * pos[:, 0])
    u = rho ** (gamma - 1) / (gamma * (gamma - 1))
    gas = GasState(pos=pos, vel=np.zeros_like(pos), mass=np.full(len(pos), dx**3), u=u,
                   h=1.55 * dx, rho=rho)
    return gas, None, np.array([1.0, width, width])


def _sedov(scene: Scene):
    """Sedov-Taylor blast: E = 1 deposited at the centre of a periodic unit box
    [-0.5, 0.5)^3 of rho = 1 (cubic lattice, initial.resolution particles per unit length).

    The energy is spread over the central particles with the SPH kernel of the particles'
    own smoothing length, u_i = E W(r_i, h0) / sum_j m_j W(r_j, h0), so that sum m_i u_i = E
    exactly; the background has P = 1e-5 (a cold medium: the strong-shock similarity solution
    applies, and the initial Courant step is set by the hot spot, not the background).
    """
    from hybrid.sph.density import h_from_density
    from hybrid.kernels import KERNEL_IDS, kernel_w_np

    res = scene.initial.resolution
    gamma = (scene.eos or EOSParams()).gamma
    sph = scene.sph
    dx = 1.0 / res
    pos = _lattice(res, res, res, dx, (-0.5, -0.5, -0.5))
    n = len(pos)
    m = dx**3
    h0 = h_from_density(m, 1.0, sph.n_neighbours)
    w = kernel_w_np(np.linalg.norm(pos, axis=1), h0, KERNEL_IDS[sph.kernel])
    p_background = 1e-5
    u = p_background / (gamma - 1) + SEDOV_ENERGY * w / np.sum(m * w)
    gas = GasState(pos=pos, vel=np.zeros_like(pos), mass=np.full(n, m), u=u,
                   h=np.full(n, h0), rho=np.ones(n))
    return gas, None, np.ones(3)


SEDOV_ENERGY = 1.0

def _star(scene: Scene):
    """An isolated SPH star at rest at the origin, relaxed (from the cache when it exists)."""
    from hybrid.stars.build import build_star
    from hybrid.units import get_units

    if scene.star.point_mass:
        raise SceneError("star.point_mass", "initial.kind = 'star' evolves an SPH star; a "
                         "point-mass star needs initial.kind = 'encounter'")
    st = scene.star
    gas, profile, info = build_star(scene, get_units(scene.units.constants))
    pts = None
    if st.core_mass > 0:
        # the softened core (hybrid.stars.core) at the centre, at rest
        pts = _points([st.core_mass], np.zeros((1, 3)), np.zeros((1, 3)), ["core"],
                      [st.core_softening])
    return gas, pts, np.zeros(3), {"relaxation": info, "profile": profile}


def _evrard(scene: Scene):
    """Evrard (1988) collapse: M = R = G = 1, rho = 1 / (2 pi r) (so M(r) = r^2), u = 0.05,
    at rest; an hcp ball stretch-mapped to M(r) = r^2, initial.n_particles particles."""
    from hybrid.stars.placement import hcp_ball
    from hybrid.sph.density import h_from_density

    n = scene.initial.n_particles
    ball = hcp_ball(n)
    r0 = np.linalg.norm(ball, axis=1)
    r = np.minimum(r0, 1.0) ** 1.5  # M(r) = r^2 = r0^3
    pos = ball * np.where(r0 > 0, r / np.where(r0 > 0, r0, 1.0), 0.0)[:, None]
    mass = np.full(n, 1.0 / n)
    rho = 1.0 / (2.0 * np.pi * np.maximum(r, 1e-3))
    nn = (scene.sph.n_neighbours if scene.sph is not None else 128)
    gas = GasState(pos=pos, vel=np.zeros_like(pos), mass=mass, u=np.full(n, 0.05),
                   h=h_from_density(mass, rho, nn), rho=rho)
    return gas, None, np.zeros(3)


_BUILDERS = {"encounter": _encounter, "sod": _sod, "wave": _wave, "sedov": _sedov, "star": _star,
             "evrard": _evrard}
assert set(_BUILDERS) == set(INITIAL_KINDS), "every initial.kind needs a builder"

"""Scenes: the typed, validated description of one run.

A scene is a set of sections, one dataclass each ([run], [units], [initial], [star], [bh],
[orbit], [sph], [eos], [gravity], [timestep], [accretion], [output]); see docs/scenes.md and
DESIGN.md "Scene keys". A section that is absent switches its physics off ([run], [units],
[initial], [timestep] and [output] are always there, with their defaults). Scenes are loaded
from TOML, built in Python, overridden by ``section.key=value`` strings (the CLI's
``--set``), and written back fully resolved (every key of every present section, defaults
filled in), so that a run directory's ``scene.toml`` reproduces the run.

Every bad input raises :class:`SceneError` naming the key and the allowed range; nothing is
written before a scene has validated.
"""
from __future__ import annotations

import dataclasses
from dataclasses import dataclass, field, fields
import math
import os
from pathlib import Path
import tomllib
from typing import Any, Optional
import warnings

__all__ = ["Scene", "SceneError", "SECTIONS", "INITIAL_KINDS", "load_scene",
           "scene_from_dict", "resume_scene", "RESUME_KEYS"]


class SceneError(ValueError):
    """Bad scene input; ``key`` is the dotted key at fault (``orbit.periastron``)."""

    def __init__(self, key: str, message: str):
        self.key = key
        super().__init__(f"{key}: {message}")


def _p(default, doc: str, *, lo=None, lo_open=False, hi=None, hi_open=False, choices=None,
       unit: str = "", optional: bool = False, inf_ok: bool = False):
    """A scene parameter: default, one-line doc, allowed range or choices, unit; a float
    may be infinite only with inf_ok (a limit that is off)."""
    return field(default=default, metadata=dict(doc=doc, lo=lo, lo_open=lo_open, hi=hi,
                                                 hi_open=hi_open, choices=choices, unit=unit,
                                                 optional=optional, inf_ok=inf_ok))


# --------------------------------------------------------------------------------------------
# Sections
# --------------------------------------------------------------------------------------------
@dataclass
class RunParams:
    t_end: float = _p(1000.0, "end time of the run", lo=0.0, lo_open=True, unit="t_unit")
    max_steps: int = _p(100_000_000, "stop after this many steps", lo=1)
    seed: int = _p(12345, "random seed of any stage that draws random numbers (none does "
                   "today: every placement is a deterministic lattice, so a run repeats bit "
                   "for bit without it); recorded in the resolved scene", lo=0)
    name: str = _p("run", "name of the run (used in file headers)")
    dt_floor: float = _p(1e-9, "stop with a crash snapshot if the step falls below this",
                         lo=0.0, unit="t_unit")


@dataclass
class UnitsParams:
    constants: str = _p("iau", "physical constant set", choices=("iau", "starsmasher"))


@dataclass(frozen=True)
class InitialKind:
    """What a set-up (initial.kind) is, for the checks and the stage list; its builder is
    in hybrid.initial."""

    star: bool = False          # built from [star] (an SPH star, or a point mass)
    box: bool = False           # an SPH test box (gas without a star)
    periodic: bool = False      # a periodic box (no self-gravity there)
    self_bound: bool = False    # held together by self-gravity (needs it)


# Every initial.kind: the one table the scene's checks, its gas and point masses, and the
# builders of hybrid.initial are keyed by.
INITIAL_KINDS = {
    "encounter": InitialKind(star=True),
    "star": InitialKind(star=True, self_bound=True),
    "sod": InitialKind(box=True, periodic=True),
    "sedov": InitialKind(box=True, periodic=True),
    "evrard": InitialKind(box=True, self_bound=True),
    "wave": InitialKind(box=True, periodic=True),
}


@dataclass
class InitialParams:
    kind: str = _p("encounter", "what to set up", choices=tuple(INITIAL_KINDS))
    resolution: int = _p(256, "test boxes: particles per unit length (left state for sod)", lo=2)
    n_particles: int = _p(10_000, "evrard: number of particles", lo=2)
    amplitude: float = _p(0.01, "wave: relative density amplitude", lo=0.0, hi=0.5)


@dataclass
class StarParams:
    mass: float = _p(8.0, "stellar mass", lo=0.0, lo_open=True, unit="Msun")
    radius: float = _p(3.821, "stellar radius", lo=0.0, lo_open=True, unit="Rsun")
    point_mass: bool = _p(False, "treat the star as a REBOUND point mass (orbit only, no SPH)")
    profile: str = _p("polytrope", "'polytrope' or the path of a MESA / StarSmasher-TWIN profile")
    profile_fallback: str = _p("none", "when star.profile names a file that is not there: "
                               "'none' refuses the scene, 'polytrope' uses the "
                               "star.polytrope_n polytrope of the same mass and radius and "
                               "says so (scene.notices; the CLI prints a note)",
                               choices=("none", "polytrope"))
    polytrope_n: float = _p(3.0, "polytropic index", lo=0.0, hi=5.0, hi_open=True)
    n_particles: int = _p(10_000, "number of SPH particles", lo=1)
    placement: str = _p("equal_mass", "'equal_mass': equal-mass particles, an hcp lattice "
                        "stretched onto the profile (StarSmasher's equalmass = 1); "
                        "'uniform_number': the lattice unstretched, masses proportional to "
                        "the profile's density (StarSmasher's equalmass = 0, its default)",
                        choices=("equal_mass", "uniform_number"))
    relax: bool = _p(True, "relax the star before the run")
    relax_time_tdyn: float = _p(15.0, "longest relaxation, in dynamical times sqrt(R^3/GM)",
                                lo=0.0, lo_open=True)
    relax_tolerance: float = _p(1e-6, "relaxation stops when E_kin/|E_pot| falls below this",
                                lo=0.0, lo_open=True)
    relax_damping_tdyn: float = _p(0.1, "velocity damping time during relaxation, in "
                                   "dynamical times", lo=0.0, lo_open=True)
    relax_courant: float = _p(0.6, "Courant factor of the relaxation steps (the damped "
                              "relaxation need not be time-accurate)", lo=0.0, lo_open=True,
                              hi=1.0)
    mu: float = _p(0.62, "mean molecular weight when the profile has no composition",
                   lo=0.0, lo_open=True)
    core_mass: float = _p(0.0, "mass of a point-mass stellar core (0: none)", lo=0.0, unit="Msun")
    core_softening: float = _p(0.0, "softening length of the core point mass", lo=0.0,
                               unit="Rsun")


@dataclass
class BHParams:
    mass: float = _p(15.0, "black-hole mass", lo=0.0, lo_open=True, unit="Msun")
    softening: float = _p(0.1, "softening length of gas <-> BH gravity", lo=0.0, unit="Rsun")


@dataclass
class OrbitParams:
    periastron: float = _p(3.9, "periastron separation q", lo=0.0, lo_open=True, unit="Rsun")
    semimajor_axis: Optional[float] = _p(None, "semimajor axis a (> q bound, < 0 hyperbolic); "
                                         "give this or eccentricity", unit="Rsun", optional=True)
    eccentricity: Optional[float] = _p(None, "eccentricity e (< 1 bound, 1 parabolic, > 1 "
                                       "hyperbolic); give this or semimajor_axis", lo=0.0,
                                       optional=True)
    separation: float = _p(10.0, "start separation on the incoming branch", lo=0.0,
                           lo_open=True, unit="Rsun")


@dataclass
class SPHParams:
    kernel: str = _p("wendland_c4", "smoothing kernel (support 2h)",
                     choices=("wendland_c4", "cubic_spline"))
    n_neighbours: int = _p(128, "target number of neighbours inside 2h (Wendland C4 needs "
                           "~100+, Dehnen & Aly 2012; cubic spline ~58)", lo=8)
    hfloor: float = _p(0.0, "smallest smoothing length (thesis eq. 3.1, c)", lo=0.0,
                       unit="Rsun")
    hceiling: float = _p(math.inf, "largest smoothing length (thesis eq. 3.1, a + c; inf: "
                         "none)", lo=0.0, lo_open=True, unit="Rsun", inf_ok=True)
    h_law: str = _p("neighbours", "how h follows rho: neighbours (n_neighbours inside 2h, "
                    "clamped to [hfloor, hceiling]) or limited (StarSmasher's limited h, "
                    "thesis eq. 3.1: h = hfloor + 1/(1/(hceiling - hfloor) + b_i rho^(1/3)), "
                    "b_i from m_i and n_neighbours)", choices=("neighbours", "limited"))
    courant: float = _p(0.3, "safety factor of all timestep criteria", lo=0.0, lo_open=True,
                        hi=1.0)
    av_alpha: float = _p(1.0, "artificial viscosity alpha", lo=0.0)
    av_beta: float = _p(2.0, "artificial viscosity beta", lo=0.0)
    balsara: bool = _p(True, "Balsara (1995) shear switch on the viscosity")
    viscosity: str = _p("standard", "viscosity form: Monaghan 1992 ('standard'), "
                        "signal-velocity (Monaghan 1997, 'signal') or StarSmasher's balAV3.f "
                        "(nav = 3, 'starsmasher': each side its own Pi_i, c^2 = 5/3 P/rho)",
                        choices=("standard", "signal", "starsmasher"))


@dataclass
class EOSParams:
    kind: str = _p("ideal", "equation of state", choices=("ideal", "ideal+radiation"))
    gamma: float = _p(5.0 / 3.0, "adiabatic index of the gas", lo=1.0, lo_open=True)


@dataclass
class GravityParams:
    self_gravity: bool = _p(True, "gas self-gravity (Barnes-Hut tree)")
    theta: float = _p(0.5, "tree opening angle: the geometric criterion b_max < theta d, "
                      "and the relative criterion's cap (it also requires it; its first "
                      "|a| comes from a pass by this angle)", lo=0.0, hi=1.5)
    opening: str = _p("relative", "tree opening criterion: 'relative' (node error below "
                      "alpha |a|, Springel 2005 eq. 18, and the angle theta) or 'geometric' "
                      "(the angle alone). At alpha 3e-4 the relative one takes the tree's "
                      "energy floor off the thesis encounter (energy error second order in "
                      "the step, like direct summation) for ~7% more time per coupled step "
                      "than theta 0.5 alone (docs/accuracy.md)",
                      choices=("geometric", "relative"))
    alpha: float = _p(3e-4, "tolerance of the relative opening criterion (thesis star, N = "
                      "1e4: median force error 1.4e-4, 99th percentile 4.1e-4, against "
                      "2.6e-4 and 2.7e-3 at theta 0.5 alone; docs/accuracy.md)", lo=0.0, lo_open=True, hi=0.1)
    quadrupole: bool = _p(True, "add node quadrupoles to the monopoles (RMS force error "
                          "~3e-4 instead of ~2e-3 at theta 0.5)")
    method: str = _p("tree", "'tree' (Barnes-Hut) or 'direct' (O(N^2) summation, the "
                     "reference)", choices=("tree", "direct"))
    energy_theta: float = _p(0.2, "opening angle of the extra walk that measures E_pot for "
                             "each diagnostics row when it is below gravity.theta (or with "
                             "the relative criterion); 0: the step's own potential. The "
                             "step's tree potential at theta 0.5 is off by ~3e-5 of E_pot "
                             "and that error moves with the gas, which the energy diagnostic "
                             "would show as drift (docs/accuracy.md)", lo=0.0, hi=1.5)
    zero_net_force: bool = _p(True, "remove the tree's net self-gravity force (zero for exact "
                              "gravity) so momentum is conserved to round-off")
    point_mass_softening: str = _p("point_mass", "gas <-> point-mass softening: 'point_mass' "
                                   "(each point mass a mass spread over its own softening "
                                   "length) or 'average' (StarSmasher's 1/2 [F(r, eps) + "
                                   "F(r, h_i)] with each gas particle's own h, and its grad-h "
                                   "term; second order with one global step and with the "
                                   "split, docs/scenes.md)", choices=("point_mass", "average"))


@dataclass
class TimestepParams:
    """The Bridge's step choice and fast/slow split (hybrid.bridge): they act on every point
    mass (the BH, a point-mass star, a star's core)."""

    proximity_factor: float = _p(0.25, "the proximity limits on the step (r / v and "
                                 "sqrt(r / a) to each point mass) are sph.courant times this",
                                 lo=0.0, lo_open=True, hi=1.0)
    subcycle: bool = _p(True, "give the gas <-> point-mass forces their own shorter substeps "
                        "inside the SPH step (r-RESPA, Tuckerman et al. 1992), set by the "
                        "proximity limits; false: one global step for everything")
    subcycle_fraction: float = _p(0.05, "with timestep.subcycle, the largest fraction of the "
                                  "gas whose hydro pairs also take the substeps (the "
                                  "particles with the shortest steps, near the point masses)",
                                  lo=0.0, hi=1.0)
    proximity: str = _p("hybrid", "the proximity limits: 'hybrid' (each gas particle's r / v "
                        "and sqrt(r / a) to each point mass, softened, x sph.courant x "
                        "proximity_factor) or 'starsmasher' (tstep.f's limit of a compact "
                        "object: 1 / (v / (cn5 r) + sqrt(a / r) / cn6) with r^2 = d^2 + cn7 "
                        "eps^2 and v, a relative)", choices=("hybrid", "starsmasher"))
    sph: str = _p("hybrid", "the gas particles' own limits: 'hybrid' (sph.courant x the "
                  "smallest of h / v_sig, sqrt(h / |a|) and u / |du/dt| where du/dt < 0) or "
                  "'starsmasher' (tstep.f: 1 / (1/dt1 + 1/dt2 + 1/dt3 + 1/dt4) with "
                  "dt1 = cn1 h / sqrt(uijmax), dt2 = cn2 sqrt(h / |a - abar|), "
                  "dt3 = cn3 u / |du/dt|, dt4 = cn4 sqrt(uijmax) / |a - abar|; "
                  "hybrid.sph.timestep)", choices=("hybrid", "starsmasher"))
    cn1: float = _p(0.5, "StarSmasher's cn1 (timestep.sph = 'starsmasher'; init.f's default)",
                    lo=0.0, lo_open=True)
    cn2: float = _p(0.06, "StarSmasher's cn2 (timestep.sph = 'starsmasher'; 1e30 or inf: off)",
                    lo=0.0, lo_open=True, inf_ok=True)
    cn3: float = _p(0.06, "StarSmasher's cn3 (timestep.sph = 'starsmasher')", lo=0.0,
                    lo_open=True)
    cn4: float = _p(1e30, "StarSmasher's cn4 (timestep.sph = 'starsmasher'; 1e30 or inf: off)",
                    lo=0.0, lo_open=True, inf_ok=True)
    cn5: float = _p(0.02, "StarSmasher's cn5 (timestep.proximity = 'starsmasher')", lo=0.0,
                    lo_open=True)
    cn6: float = _p(0.02, "StarSmasher's cn6 (timestep.proximity = 'starsmasher')", lo=0.0,
                    lo_open=True)
    cn7: float = _p(4.0, "StarSmasher's cn7 (timestep.proximity = 'starsmasher')", lo=0.0)
    dynamical_limit: bool = _p(False, "with timestep.proximity = 'starsmasher', each gas "
                               "particle's compact-object limit is also at most cn6 (r^3 / G "
                               "M)^(1/2) (r as there): the well's own time, which tstep.f's "
                               "sqrt(a / r) misses where pressure holds the gas up in the "
                               "well (a = the net acceleration; ours, not StarSmasher's; "
                               "docs/scenes.md)")
    substep_factor: float = _p(0.25, "with timestep.subcycle, the proximity limits of the "
                               "substeps (and of a global step when no split pays) are "
                               "those of the step times this (gas orbiting deep in a point "
                               "mass's softening drifts in energy steeply with its step, the "
                               "rest of the gas does not pay for it)", lo=0.0, lo_open=True,
                               hi=1.0)
    levels: int = _p(1, "with timestep.subcycle, the most power-of-two levels of substeps for "
                     "the fast gas (individual block timesteps, each particle on the longest "
                     "substep its limits allow, with the Saitoh & Makino 2009 limiter); 1: "
                     "every fast particle on the shortest substep (hybrid.bridge)", lo=1,
                     hi=12)


@dataclass
class AccretionParams:
    """The accretion-feedback layer on the BH (hybrid.bh; Seitanakis 2019, sec. 2.2-2.4)."""

    model: str = _p("none", "how the feedback energy is shared among the gas (hybrid.bh."
                    "feedback): PK the kernels containing the BH (thesis eq. 2.17), S a kernel "
                    "of support r_fb on the BH (2.19), S_thesis the thesis's Fortran S "
                    "(weights / h_i^3), T uniform per unit mass within r_fb (2.18), K the BH's "
                    "own kernel over k_neighbours (Liu et al. 2016); none: no stage",
                    choices=("none", "PK", "S", "S_thesis", "T", "K"))
    alpha_bondi: float = _p(100.0, "Bondi-Hoyle boost factor alpha (thesis eq. 2.14a)",
                            lo=0.0, lo_open=True)
    alpha_edd: float = _p(1.0, "Eddington scaling alpha_E (thesis eq. 2.14b; 100: "
                          "super-Eddington)", lo=0.0, lo_open=True)
    # from 1e-6: below, L_Edd / (eps_r c^2) overflows toward a rate that means nothing
    # (ADAFs reach ~1e-3; 1e-300 divided by zero in eq. 2.14b, 2026-12-17)
    eps_r: float = _p(0.1, "radiative efficiency eps_r (eqs. 2.14b, 2.16)", lo=1e-6,
                      hi=1.0)
    eps_f: float = _p(0.05, "feedback coupling efficiency eps_f (eq. 2.16)", lo=0.0, hi=1.0)
    r_fb: float = _p(4.0, "feedback radius of the S, S_thesis and T models", lo=0.0,
                     lo_open=True, unit="Rsun")
    k_neighbours: int = _p(0, "neighbours in the BH's own kernel (model K); 0: "
                           "sph.n_neighbours", lo=0)
    sound_speed: str = _p("thesis", "sound speed at the BH: thesis (5/3 <P/rho>, as the "
                          "thesis's code) or eos (<Gamma_1 P/rho> of the EOS)",
                          choices=("thesis", "eos"))
    sink: bool = _p(False, "the BH swallows gas (Bate, Bonnell & Price 1995, as Phantom): "
                    "within f_acc r_acc always, within r_acc when bound to it, more bound to "
                    "it than to any other point mass and with j < sqrt(G M r_acc); mass, "
                    "momentum and angular momentum go to the BH (its mass grows), the energy "
                    "to the ledger e_acc_cum")
    r_acc: float = _p(0.0, "accretion radius of the sink; 0: 2 bh.softening (where the "
                      "BH's softened pull departs from Newton's)", lo=0.0, unit="Rsun")
    f_acc: float = _p(0.8, "fraction of r_acc inside which gas is swallowed unchecked "
                      "(Phantom's f_acc)", lo=0.0, lo_open=True, hi=1.0)
    predict: bool = _p(False, "the sink also swallows, at the step's start, the gas whose "
                       "two-body orbit about the BH would carry it inside f_acc r_acc before "
                       "the step ends (a plunge the substeps would otherwise integrate into "
                       "the BH's softening)")
    rate: str = _p("bondi", "the accretion rate that powers the feedback: bondi (Bondi-Hoyle "
                   "at the BH, eqs. 2.14-2.15, as the thesis) or sink (the mass the sink "
                   "swallowed over the step), both capped at alpha_edd Mdot_Edd",
                   choices=("bondi", "sink"))
    fallback: str = _p("none", "where the model's set is empty while Edot_fb > 0 (S, "
                       "S_thesis, T with a kernel reaching the BH from beyond r_fb): none heats "
                       "nobody, as the thesis (the energy is not booked in e_fb_cum); PK shares "
                       "it among the particles whose kernel contains the BH (eq. 2.17)",
                       choices=("none", "PK"))

    def accretion_radius(self, bh) -> float:
        """r_acc, or 2 bh.softening when r_acc = 0 [Rsun]."""
        return self.r_acc if self.r_acc > 0.0 else 2.0 * bh.softening


@dataclass
class OutputParams:
    snapshot_dt: float = _p(10.0, "interval between snapshots", lo=0.0, lo_open=True,
                            unit="t_unit")
    diagnostics_dt: float = _p(0.1, "interval between diagnostics rows", lo=0.0, lo_open=True,
                               unit="t_unit")
    checkpoint_dt: float = _p(100.0, "interval between checkpoints", lo=0.0, lo_open=True,
                              unit="t_unit")


SECTIONS: dict[str, type] = {
    "run": RunParams,
    "units": UnitsParams,
    "initial": InitialParams,
    "star": StarParams,
    "bh": BHParams,
    "orbit": OrbitParams,
    "sph": SPHParams,
    "eos": EOSParams,
    "gravity": GravityParams,
    "timestep": TimestepParams,
    "accretion": AccretionParams,
    "output": OutputParams,
}
# The most outputs of one kind a run may ask for (run.t_end / output.*_dt).
MAX_OUTPUTS = 1e7
# Sections that are always present (defaults when absent from the TOML).
ALWAYS = ("run", "units", "initial", "timestep", "output")
# Keys that have moved: a scene that still uses the old name is told the new one.
MOVED = {f"bh.{k}": f"timestep.{k}" for k in ("proximity_factor", "subcycle",
                                              "subcycle_fraction", "substep_factor")}


# --------------------------------------------------------------------------------------------
# Value checking
# --------------------------------------------------------------------------------------------
def _type_name(t) -> str:
    return {float: "a number", int: "an integer", bool: "true or false", str: "a string"}[t]


def _base_type(f: dataclasses.Field):
    t = f.type if not isinstance(f.type, str) else eval(f.type, globals())  # noqa: S307
    if t in (float, int, bool, str):
        return t
    return float  # Optional[float]


def _coerce(key: str, f: dataclasses.Field, value: Any):
    """Check type and range of one value; return it in its canonical type."""
    t = _base_type(f)
    meta = f.metadata
    if value is None:
        if meta.get("optional"):
            return None
        raise SceneError(key, "a value is required")
    if t is bool:
        if not isinstance(value, bool):
            raise SceneError(key, f"got {value!r}: must be true or false")
        return value
    if t is str:
        if not isinstance(value, str):
            raise SceneError(key, f"got {value!r}: must be a string")
    elif t is int:
        if isinstance(value, bool) or not isinstance(value, int):
            if isinstance(value, float) and value.is_integer():
                value = int(value)
            else:
                raise SceneError(key, f"got {value!r}: must be an integer")
    elif t is float:
        if isinstance(value, bool) or not isinstance(value, (int, float)):
            raise SceneError(key, f"got {value!r}: must be a number")
        value = float(value)
        if math.isnan(value):
            raise SceneError(key, "got nan: must be a number")
        if math.isinf(value) and not meta.get("inf_ok"):
            # run.t_end = inf would run forever, an infinite length or mass means nothing
            raise SceneError(key, f"got {value!r}: must be finite")
    choices = meta.get("choices")
    if choices is not None and value not in choices:
        raise SceneError(key, f"got {value!r}: must be one of {', '.join(map(repr, choices))}")
    lo, hi = meta.get("lo"), meta.get("hi")
    unit = f" {meta['unit']}" if meta.get("unit") else ""
    if lo is not None and (value < lo or (meta.get("lo_open") and value == lo)):
        op = ">" if meta.get("lo_open") else ">="
        rng = f"must be {op} {lo:g}{unit}"
        if hi is not None:
            rng += f" and {'<' if meta.get('hi_open') else '<='} {hi:g}"
        raise SceneError(key, f"got {value!r}: {rng}")
    if hi is not None and (value > hi or (meta.get("hi_open") and value == hi)):
        op = "<" if meta.get("hi_open") else "<="
        raise SceneError(key, f"got {value!r}: must be {op} {hi:g}{unit}")
    return value


def _build_section(name: str, values: dict):
    cls = SECTIONS[name]
    known = {f.name: f for f in fields(cls)}
    if not isinstance(values, dict):
        raise SceneError(name, f"must be a table [{name}], got {values!r}")
    kwargs = {}
    for k, v in values.items():
        if f"{name}.{k}" in MOVED:
            raise SceneError(f"{name}.{k}", f"moved to {MOVED[f'{name}.{k}']} (the split acts "
                             "on every point mass, not only the BH)")
        if k not in known:
            raise SceneError(f"{name}.{k}",
                             f"unknown key (known keys of [{name}]: {', '.join(known)})")
        kwargs[k] = _coerce(f"{name}.{k}", known[k], v)
    return cls(**kwargs)


# --------------------------------------------------------------------------------------------
# Scene
# --------------------------------------------------------------------------------------------
@dataclass
class Scene:
    """A fully typed run description. ``None`` for a section means that physics is off."""

    run: RunParams = field(default_factory=RunParams)
    units: UnitsParams = field(default_factory=UnitsParams)
    initial: InitialParams = field(default_factory=InitialParams)
    timestep: TimestepParams = field(default_factory=TimestepParams)
    output: OutputParams = field(default_factory=OutputParams)
    star: Optional[StarParams] = None
    bh: Optional[BHParams] = None
    orbit: Optional[OrbitParams] = None
    sph: Optional[SPHParams] = None
    eos: Optional[EOSParams] = None
    gravity: Optional[GravityParams] = None
    accretion: Optional[AccretionParams] = None
    # Where relative profile paths are resolved from (the TOML file's folder); not a key.
    base_dir: Path = field(default_factory=Path.cwd, repr=False, compare=False)
    # What resolving the scene changed, one line each (a profile fallback); not a key.
    notices: tuple = field(default=(), repr=False, compare=False)

    # -- construction ---------------------------------------------------------------------
    @classmethod
    def from_toml(cls, path: str | os.PathLike, overrides: list[str] | None = None) -> "Scene":
        """Load a TOML scene file and apply ``section.key=value`` overrides."""
        path = Path(path)
        try:
            text = path.read_text()
        except OSError as exc:
            raise SceneError("scene", f"cannot read {path}: {exc.strerror}") from None
        except UnicodeDecodeError:
            raise SceneError("scene", f"{path} is not a text file (a TOML scene is UTF-8 "
                             "text)") from None
        if not text.strip():
            raise SceneError("scene", f"{path} is empty")
        try:
            data = tomllib.loads(text)
        except tomllib.TOMLDecodeError as exc:
            raise SceneError("scene", f"{path} is not valid TOML: {exc}") from None
        return scene_from_dict(data, overrides, base_dir=path.resolve().parent)

    def with_overrides(self, overrides: list[str]) -> "Scene":
        """A new scene with ``section.key=value`` overrides applied (and validated)."""
        new = scene_from_dict(self.to_dict(), overrides, base_dir=self.base_dir)
        return dataclasses.replace(new, notices=self.notices + new.notices)

    def replace(self, **sections) -> "Scene":
        """A validated copy with whole sections replaced (``scene.replace(bh=None)``)."""
        new = dataclasses.replace(self, **sections)
        new.validate()
        return new

    # -- queries -----------------------------------------------------------------------------
    def sections(self) -> dict[str, Any]:
        """Present sections, in canonical order."""
        return {name: getattr(self, name) for name in SECTIONS if getattr(self, name) is not None}

    @property
    def initial_kind(self) -> InitialKind:
        return INITIAL_KINDS[self.initial.kind]

    @property
    def has_gas(self) -> bool:
        """True when SPH particles exist (a star that is not a point mass, or a test box)."""
        if self.initial_kind.box:
            return True
        return self.star is not None and not self.star.point_mass

    def profile_path(self) -> Optional[Path]:
        """The resolved path of a tabulated stellar profile, or None for a polytrope."""
        if self.star is None or self.star.profile == "polytrope":
            return None
        p = Path(os.path.expandvars(os.path.expanduser(self.star.profile)))
        return p if p.is_absolute() else (self.base_dir / p)

    @property
    def point_mass_kinds(self) -> tuple[str, ...]:
        """Kinds of REBOUND point masses the scene creates, in creation order."""
        kinds = []
        if self.bh is not None:
            kinds.append("bh")
        if self.star is not None and self.initial_kind.star:
            if self.star.point_mass:
                kinds.append("star")
            elif self.star.core_mass > 0:
                kinds.append("core")
        return tuple(kinds)

    # -- validation -----------------------------------------------------------------------
    def validate(self) -> "Scene":
        """Cross-section checks that single keys cannot express. Returns self."""
        for name in ("diagnostics_dt", "snapshot_dt", "checkpoint_dt"):
            dt = getattr(self.output, name)
            if self.run.t_end / dt > MAX_OUTPUTS:
                raise SceneError(f"output.{name}", f"got {dt:g}: {self.run.t_end / dt:.3g} "
                                 f"outputs to run.t_end = {self.run.t_end:g} (at most "
                                 f"{MAX_OUTPUTS:.0e}: a run that would do nothing but write)")
        kind = self.initial.kind
        ik = self.initial_kind
        if kind == "encounter":
            for sec in ("star", "bh", "orbit"):
                if getattr(self, sec) is None:
                    raise SceneError(sec, f"initial.kind = 'encounter' needs a [{sec}] section")
        if kind == "star" and self.star is None:
            raise SceneError("star", "initial.kind = 'star' needs a [star] section")
        if ik.self_bound and (self.gravity is None or not self.gravity.self_gravity):
            raise SceneError("gravity.self_gravity", f"initial.kind = {kind!r} is held "
                             "together by self-gravity: add [gravity] with self_gravity = true")
        if self.orbit is not None:
            self._validate_orbit()
        if self.star is not None:
            if self.star.core_mass >= self.star.mass:
                raise SceneError("star.core_mass", f"got {self.star.core_mass!r}: must be < "
                                 f"star.mass = {self.star.mass:g} Msun")
            if self.star.core_mass > 0 and self.star.core_softening <= 0:
                raise SceneError("star.core_softening",
                                 "must be > 0 Rsun when star.core_mass > 0")
            p = self.profile_path()
            if p is not None and not p.is_file():
                raise SceneError("star.profile", f"profile file not found: {p}")
            if self.has_gas and self.sph is not None and \
                    self.star.n_particles < self.sph.n_neighbours:
                raise SceneError("star.n_particles", f"got {self.star.n_particles}: an SPH "
                                 f"star needs at least sph.n_neighbours = "
                                 f"{self.sph.n_neighbours} particles (its kernels must find "
                                 "their neighbours)")
        if self.sph is not None and self.sph.h_law == "neighbours":
            from hybrid.kernels import MIN_NEIGHBOURS

            n_min = MIN_NEIGHBOURS[self.sph.kernel]
            if self.sph.n_neighbours <= n_min:
                raise SceneError("sph.n_neighbours", f"got {self.sph.n_neighbours}: with the "
                                 f"{self.sph.kernel} kernel a particle's own share of its "
                                 f"density exceeds what {self.sph.n_neighbours} neighbours "
                                 f"stand for at any h; give more than {n_min:.1f} (the "
                                 "kernel's usual: Wendland C4 ~100+, cubic spline ~58)")
        if self.sph is not None and self.sph.hfloor >= self.sph.hceiling:
            raise SceneError("sph.hfloor", f"got {self.sph.hfloor!r}: must be < sph.hceiling "
                             f"= {self.sph.hceiling:g} Rsun")
        if self.gravity is not None and self.gravity.self_gravity and ik.periodic:
            raise SceneError("gravity.self_gravity", f"initial.kind = {kind!r} is a periodic "
                             "box; self-gravity is open-boundary only (set it false or "
                             "remove [gravity])")
        acc = self.accretion
        if acc is not None and (acc.model != "none" or acc.sink):
            key = "accretion.model" if acc.model != "none" else "accretion.sink"
            if self.bh is None:
                raise SceneError(key, "needs a [bh] section")
            if not self.has_gas:
                raise SceneError(key, "needs SPH gas to feed the BH (a star that is not a "
                                 "point mass)")
        if acc is not None and acc.sink and acc.accretion_radius(self.bh) <= 0.0:
            raise SceneError("accretion.r_acc", "must be > 0 Rsun (or bh.softening > 0 for "
                             "its default, 2 bh.softening)")
        ts = self.timestep
        if ts is not None and ts.dynamical_limit and ts.proximity != "starsmasher":
            raise SceneError("timestep.dynamical_limit", "acts on StarSmasher's compact-object "
                             "limit: needs timestep.proximity = 'starsmasher' (the 'hybrid' "
                             "limits' sqrt(r / a) already takes the point mass's pull alone)")
        if acc is not None and acc.rate == "sink" and not acc.sink:
            raise SceneError("accretion.rate", "'sink' needs accretion.sink = true (the rate "
                             "is the mass the sink swallows)")
        return self

    def _validate_orbit(self):
        o = self.orbit
        if (o.semimajor_axis is None) == (o.eccentricity is None):
            raise SceneError("orbit.semimajor_axis",
                             "give exactly one of orbit.semimajor_axis and orbit.eccentricity")
        q = o.periastron
        if o.semimajor_axis is not None:
            a = o.semimajor_axis
            if 0.0 <= a < q or a == 0.0:
                raise SceneError("orbit.semimajor_axis",
                                 f"got {a!r}: must be >= orbit.periastron = {q:g} Rsun "
                                 "(bound) or < 0 (hyperbolic)")
            e = 1.0 - q / a
            if a > 0.0 and not e < 1.0:
                # q / a below the double's resolution: the ellipse rounds to a radial line,
                # whose state (r = p / (1 + e cos f), p = 0) cannot be placed
                raise SceneError("orbit.periastron",
                                 f"got {q!r}: with orbit.semimajor_axis = {a:g} the orbit's "
                                 "eccentricity rounds to 1 (q / a < 1e-16); give a "
                                 "periastron above ~1e-12 of the semimajor axis")
        else:
            e = o.eccentricity
        if o.separation < q:
            raise SceneError("orbit.separation", f"got {o.separation!r}: must be >= "
                             f"orbit.periastron = {q:g} Rsun")
        if e < 1.0:
            apo = q * (1.0 + e) / (1.0 - e)
            if o.separation > apo * (1.0 + 1e-12):
                raise SceneError("orbit.separation",
                                 f"got {o.separation!r}: must be <= the apoastron {apo:.6g} "
                                 "Rsun of the bound orbit")

    # -- serialisation ------------------------------------------------------------------------
    def to_dict(self) -> dict[str, dict[str, Any]]:
        """Every key of every present section (None values, i.e. unset options, left out)."""
        out = {}
        for name, sec in self.sections().items():
            out[name] = {k: v for k, v in dataclasses.asdict(sec).items() if v is not None}
        return out

    def to_toml(self) -> str:
        """The fully resolved scene as TOML text; a tabulated star.profile as its absolute
        path (a relative one is resolved from the scene file's folder, which a copy of the
        text in a run directory or a snapshot does not share)."""
        lines = ["# hybrid scene, fully resolved", ""]
        resolved = self.to_dict()
        if self.profile_path() is not None:
            resolved["star"]["profile"] = str(self.profile_path().resolve())
        for name, values in resolved.items():
            lines.append(f"[{name}]")
            cls = SECTIONS[name]
            docs = {f.name: f.metadata.get("doc", "") + (f" [{f.metadata['unit']}]"
                                                        if f.metadata.get("unit") else "")
                    for f in fields(cls)}
            for k, v in values.items():
                lines.append(f"{k} = {_toml_value(v)}".ljust(36) + f"  # {docs.get(k, '')}")
            lines.append("")
        return "\n".join(lines)

    def write(self, path: str | os.PathLike) -> None:
        """Write the resolved scene to ``path`` atomically."""
        from hybrid.io.atomic import atomic_write_text

        atomic_write_text(path, self.to_toml())


def _toml_value(v) -> str:
    if isinstance(v, bool):
        return "true" if v else "false"
    if isinstance(v, int):
        return str(v)
    if isinstance(v, float):
        if math.isinf(v):
            return "inf" if v > 0 else "-inf"
        return repr(v)
    if isinstance(v, str):
        return '"' + v.replace("\\", "\\\\").replace('"', '\\"') + '"'
    raise TypeError(f"cannot write {v!r} to TOML")


def _parse_override(item: str) -> tuple[str, str, Any]:
    if "=" not in item:
        raise SceneError(item, "an override must look like section.key=value")
    key, raw = item.split("=", 1)
    key = key.strip()
    if key.count(".") != 1:
        raise SceneError(key, "an override key must look like section.key")
    section, name = key.split(".")
    raw = raw.strip()
    try:
        value = tomllib.loads(f"v = {raw}")["v"]
    except tomllib.TOMLDecodeError:
        value = raw  # a bare word is a string: --set star.profile=path/to/file
    return section, name, value


def scene_from_dict(data: dict, overrides: list[str] | None = None, *,
                    base_dir: Path | None = None) -> Scene:
    """Build and validate a Scene from nested dicts (as parsed from TOML) plus overrides."""
    data = {k: dict(v) if isinstance(v, dict) else v for k, v in data.items()}
    for item in overrides or []:
        section, name, value = _parse_override(item)
        if section not in SECTIONS:
            raise SceneError(f"{section}.{name}", f"unknown section [{section}] (known: "
                             f"{', '.join(SECTIONS)})")
        data.setdefault(section, {})[name] = value
    kwargs = {}
    for section, values in data.items():
        if section not in SECTIONS:
            raise SceneError(section, f"unknown section (known: {', '.join(SECTIONS)})")
        kwargs[section] = _build_section(section, values)
    # An orbit given by eccentricity through --set replaces a semimajor axis from the file
    # and vice versa: the override is what the user asked for last.
    if "orbit" in kwargs and overrides:
        keys = [_parse_override(o)[:2] for o in overrides]
        o = kwargs["orbit"]
        if ("orbit", "eccentricity") in keys and ("orbit", "semimajor_axis") not in keys:
            o.semimajor_axis = None
        if ("orbit", "semimajor_axis") in keys and ("orbit", "eccentricity") not in keys:
            o.eccentricity = None
    base_dir = base_dir or Path.cwd()
    notices = _profile_fallback(kwargs.get("star"), base_dir)
    for line in notices:
        warnings.warn(line, UserWarning, stacklevel=2)
    scene = Scene(**kwargs, base_dir=base_dir, notices=notices)
    return scene.validate()


#: The keys a resumed run may change (hybrid.driver.Simulation.from_checkpoint): when it
#: stops and what it writes. Every other key would change the physics of the run.
RESUME_KEYS = ("run.t_end", "run.max_steps", "run.dt_floor", "output.snapshot_dt",
               "output.diagnostics_dt", "output.checkpoint_dt")


def resume_scene(text: str, overrides: list[str], base_dir: Path) -> "Scene":
    """The resolved scene of a checkpoint (its TOML ``text``) with ``overrides`` of
    RESUME_KEYS only (SceneError naming any other key)."""
    for item in overrides:
        section, name, _ = _parse_override(item)
        if f"{section}.{name}" not in RESUME_KEYS:
            raise SceneError(f"{section}.{name}", "cannot change when resuming: it would "
                             "change the physics of the run (a resumed run may change "
                             f"{', '.join(RESUME_KEYS)})")
    with warnings.catch_warnings():
        # the resolved scene's notices were given when the run started
        warnings.simplefilter("ignore", UserWarning)
        return scene_from_dict(tomllib.loads(text), overrides, base_dir=base_dir)


def _profile_fallback(star, base_dir: Path) -> tuple[str, ...]:
    """star.profile_fallback = 'polytrope' with a profile file that is absent: the star
    becomes the polytrope (in place, so the resolved scene says what runs); the notice."""
    if star is None or star.profile == "polytrope" or star.profile_fallback != "polytrope":
        return ()
    p = Path(os.path.expandvars(os.path.expanduser(star.profile)))
    p = p if p.is_absolute() else base_dir / p
    if p.is_file():
        return ()
    star.profile = "polytrope"
    return (f"star.profile: {p} not found; using the n = {star.polytrope_n:g} polytrope of "
            f"{star.mass:g} Msun and {star.radius:g} Rsun instead (star.profile_fallback = "
            "'polytrope')",)


def load_scene(path: str | os.PathLike, overrides: list[str] | None = None) -> Scene:
    """Load and validate a scene from a TOML file (see :meth:`Scene.from_toml`)."""
    return Scene.from_toml(path, overrides)

"""What accuracy costs in time: writes docs/accuracy.md and its figures in one command.

    python benchmarks/accuracy_cost.py [--workers 2] [--out runs/accuracy] [--fresh]
        [--ns 1000,3000,10000]

Every run is one process on one core (NUMBA_NUM_THREADS=1; ``--workers`` at once, spawn
start method), so the wall times are single-core times and comparable with each other.
Each task's result is kept in OUT/<task>.json; a rerun does only the missing tasks
(``--fresh`` redoes all) and rewrites the page from them. On the 2-core machine of
docs/performance.md the whole study takes ~21 minutes (--fresh at fdf131e, the relaxed
stars cached), and N = 3e4 adds ~1 h on one core.

The studies (all on the thesis scene, data/scenes/thesis.toml, unless said):

* courant: sph.courant in {0.6, 0.3, 0.2, 0.1} at N = 1000, t = 0..8 (through the first
  periastron, thesis Fig. 3.1's stretch): the energy error (max - min of e_tot over
  abs(E0), Fig. 3.1's measure) against the mean step t / steps, per gravity setting (the tree
  with the default relative criterion, alpha 3e-4; by the opening angle theta 0.5 and 0.25;
  direct summation) and with StarSmasher's limited h; the log slope of error against mean
  dt (second order: 2).
* n: N in --ns (30000 costs ~1 h on one core) on thesis_sink.toml with the PK feedback at
  alpha_E = 100, t = 0..20: m_bound_bh, m_unbound, the smallest sep_core, the peak edot_fb
  and n_fb, the energy error and the wall time: how the answers converge with N.
* gravity: the opening angle theta and the relative criterion's alpha on the relaxed N = 1e4
  thesis star: force error against direct summation (median, 99th percentile), E_pot error,
  the walk's time (median of 3).
* kernel: kernel and neighbour number on the Sod tube (data/scenes/sod.toml at resolution
  32): the L1 density error at t = 0.2 against the exact solution, and the wall time.
* theta: the opening angle and the relative criterion's alpha on the encounter (N = 1000,
  t = 0..8, sph.courant 0.1): energy error against wall time.
* softening: bh.softening in {0.05, 0.1, 0.3, 1.0} on the encounter (N = 1000, t = 0..20:
  the BH's softening acts once it has captured gas, after the first periastron; the
  default gravity): energy error, steps, wall time, and the masses bound to the BH and
  unbound at t = 20.
* orbit: the point-mass orbit (data/scenes/orbit.toml's two bodies and a third on a wide
  circular orbit about them, 10 periods of the pair):
  REBOUND's IAS15 (what hybrid uses) against WHFast and leapfrog at fixed steps: energy
  error and wall time. hybrid offers IAS15 only; this is why.
"""
from __future__ import annotations

import argparse
import json
import multiprocessing
import os
import statistics
import subprocess
import sys
import time
from concurrent.futures import ProcessPoolExecutor, as_completed
from pathlib import Path

ROOT = Path(__file__).resolve().parents[1]
SCENES = ROOT / "data" / "scenes"
DOC = ROOT / "docs" / "accuracy.md"
IMAGES = ROOT / "docs" / "images"

COURANTS = (0.6, 0.3, 0.2, 0.1)
DEFAULT = "tree, relative alpha 3e-4 (default)"
GEOMETRIC = "gravity.opening=geometric"
COURANT_VARIANTS = {
    DEFAULT: [],
    "tree, theta 0.5": [GEOMETRIC, "gravity.theta=0.5"],
    "tree, theta 0.25": [GEOMETRIC, "gravity.theta=0.25"],
    "direct summation": ["gravity.method=direct"],
    "limited h, tree (default)": ["sph.h_law=limited", "sph.hfloor=0.015",
                                  "sph.hceiling=100"],
}
THETAS = (0.2, 0.25, 0.3, 0.4, 0.5, 0.7)
# the opening angle on the encounter, at the smallest Courant factor (where the step's own
# error is smallest); theta 0.25 and 0.5 and alpha 3e-4 are the Courant study's runs
THETA_COURANT = 0.1
THETA_RUNS = (0.2, 0.3, 0.4, 0.7)
ALPHAS = (3e-4, 1e-3, 3e-3)
ALPHA_RUNS = (1e-4, 1e-3, 3e-3)
KERNELS = (("cubic_spline", 40), ("cubic_spline", 58), ("wendland_c4", 128),
           ("wendland_c4", 200))
SOFTENINGS = (0.05, 0.1, 0.3, 1.0)
COMPANION_MASS, COMPANION_R = 10.0, 80.0   # Msun, Rsun: the orbit study's third body
ENCOUNTER = ["output.snapshot_dt=1000", "output.checkpoint_dt=1000"]


def _init_worker():
    os.environ["NUMBA_NUM_THREADS"] = "1"


# ---------------------------------------------------------------------------- the runs
def _encounter(scene_file: str, sets: list[str]) -> dict:
    """One coupled run; the answers users look at, its energy error and its wall time."""
    import numpy as np

    import hybrid
    from hybrid.analysis.diagnostics import conserved_energy

    scene = hybrid.Scene.from_toml(SCENES / scene_file, ENCOUNTER + sets)
    sim = hybrid.Simulation(scene)       # the star's set-up (relaxation, cached) is not timed
    t0 = time.perf_counter()
    sim.run()
    wall = time.perf_counter() - t0
    d = sim.diagnostics
    e = conserved_energy(d)
    return dict(wall=wall, steps=int(sim.state.steps), t=float(d["t"][-1]),
                mean_dt=float(d["t"][-1] / sim.state.steps),
                de=float(np.ptp(e) / abs(e[0])),
                m_bound_bh=float(d["m_bound_bh"][-1]), m_unbound=float(d["m_unbound"][-1]),
                sep_min=float(np.min(d["sep_core"])), edot_fb_max=float(np.max(d["edot_fb"])),
                n_fb_max=int(np.max(d["n_fb"])), m_acc=float(d["m_acc_cum"][-1]))


def task_courant(variant: str, courant: float, extra=()) -> dict:
    return _encounter("thesis.toml", ["star.n_particles=1000", "run.t_end=8",
                                      "output.diagnostics_dt=0.05", f"sph.courant={courant}",
                                      *COURANT_VARIANTS[variant], *extra])


def task_n(n: int) -> dict:
    return _encounter("thesis_sink.toml", [f"star.n_particles={n}", "run.t_end=20",
                                           "output.diagnostics_dt=0.1", "accretion.model=PK",
                                           "accretion.alpha_edd=100"])


def task_softening(eps: float) -> dict:
    return _encounter("thesis.toml", ["star.n_particles=1000", "run.t_end=20",
                                      "output.diagnostics_dt=0.05", f"bh.softening={eps}"])


def task_theta(theta: float) -> dict:
    return task_courant("tree, theta 0.5", THETA_COURANT, [f"gravity.theta={theta:g}"])


def task_alpha(alpha: float) -> dict:
    return task_courant(DEFAULT, THETA_COURANT, [f"gravity.alpha={alpha:g}"])


def task_gravity() -> dict:
    """Force and E_pot errors of the tree against direct summation on the relaxed thesis
    star (N = 1e4, the scene's kernel and neighbour number, its density pass's pair lists),
    and the walk's time."""
    import numpy as np

    import hybrid
    from hybrid.gravity.direct import direct_gravity
    from hybrid.gravity.tree import tree_gravity

    from hybrid.kernels import KERNEL_IDS
    from hybrid.sph.density import compute_density

    scene = hybrid.Scene.from_toml(SCENES / "thesis.toml", ENCOUNTER)
    gas = hybrid.Simulation(scene).gas
    kid = KERNEL_IDS[scene.sph.kernel]
    ngb = scene.sph.n_neighbours
    h = gas.h.copy()
    # the density pass's tree and pair lists, as a run's gravity walks them
    rows_, count = np.empty((gas.n, 16 * ngb), np.int32), np.empty(gas.n, np.int32)
    _, _, _, _, tree = compute_density(gas.pos, gas.mass, h, kid=kid, n_ngb=ngb,
                                       lists=(rows_, count))
    pairs = (rows_, count)
    a0, p0 = direct_gravity(gas.pos, gas.mass, h, kid)
    g0 = np.linalg.norm(a0, axis=1)
    e0 = 0.5 * np.sum(gas.mass * p0)
    a_ref = np.linalg.norm(tree_gravity(tree, gas.pos, gas.mass, h, kid, 0.5,
                                        pairs=pairs)[0], axis=1)
    t0 = time.perf_counter()
    direct_gravity(gas.pos, gas.mass, h, kid)
    rows = [dict(setting="direct summation", time=time.perf_counter() - t0, median=0.0,
                 p99=0.0, de_pot=0.0)]
    cases = [(f"theta {t:g}", t, 0.0) for t in THETAS]
    cases += [(f"relative, alpha {al:g}", 0.5, al) for al in ALPHAS]
    for name, theta, alpha in cases:
        kw = dict(pairs=pairs)
        if alpha > 0:
            kw.update(alpha=alpha, a_ref=a_ref)
        ts = []
        for _ in range(4):   # the first compiles
            t0 = time.perf_counter()
            acc, pot = tree_gravity(tree, gas.pos, gas.mass, h, kid, theta, **kw)
            ts.append(time.perf_counter() - t0)
        err = np.linalg.norm(acc - a0, axis=1) / g0
        rows.append(dict(setting=name, time=statistics.median(ts[1:]),
                         median=float(np.median(err)), p99=float(np.percentile(err, 99)),
                         de_pot=float(abs(0.5 * np.sum(gas.mass * pot) / e0 - 1.0))))
    return dict(n=int(gas.n), rows=rows)


def task_kernel(kernel: str, ngb: int) -> dict:
    import numpy as np

    import hybrid
    from hybrid.analytic.riemann import riemann_exact

    scene = hybrid.Scene.from_toml(SCENES / "sod.toml", [
        "initial.resolution=32", f"sph.kernel={kernel}", f"sph.n_neighbours={ngb}",
        "output.snapshot_dt=1", "output.checkpoint_dt=1"])
    sim = hybrid.Simulation(scene)
    t0 = time.perf_counter()
    sim.run()
    wall = time.perf_counter() - t0
    x = sim.gas.pos[:, 0]
    sel = np.abs(x) < 0.4
    ex, _, _ = riemann_exact(x[sel], sim.t, (1, 0, 1), (0.125, 0, 0.1), scene.eos.gamma)
    return dict(wall=wall, steps=int(sim.state.steps), n=int(sim.gas.n),
                l1=float(np.mean(np.abs(sim.gas.rho[sel] - ex))))


def task_orbit() -> dict:
    """The thesis orbit's two point masses for 10 periods with REBOUND's integrators
    (imported here: hybrid itself talks to REBOUND only in hybrid.nbody)."""
    import rebound

    import hybrid
    from hybrid.orbit import TwoBodyOrbit

    scene = hybrid.Scene.from_toml(SCENES / "orbit.toml")
    orb = TwoBodyOrbit.from_scene(scene)
    rel_x, rel_v = orb.relative_state()
    t_end = 10.0 * orb.period
    rows = []
    for name, dt in (("ias15", None), ("whfast", orb.period / 1000), ("whfast", orb.period / 100),
                     ("leapfrog", orb.period / 10000), ("leapfrog", orb.period / 1000)):
        sim = rebound.Simulation()
        sim.G = 1.0
        sim.add(m=orb.m1)
        sim.add(m=orb.m2, x=rel_x[0], y=rel_x[1], z=rel_x[2], vx=rel_v[0], vy=rel_v[1],
                vz=rel_v[2])
        # a third body on a circular orbit about the pair (WHFast solves a lone pair
        # exactly, so two bodies would not tell the integrators apart)
        sim.move_to_com()
        m12 = orb.m1 + orb.m2
        sim.add(m=COMPANION_MASS, x=COMPANION_R,
                vy=(m12 + COMPANION_MASS) ** 0.5 / COMPANION_R ** 0.5)
        sim.move_to_com()
        sim.integrator = name
        if dt is not None:
            sim.dt = dt
        e0 = sim.energy()
        t0 = time.perf_counter()
        sim.integrate(t_end, exact_finish_time=0)
        wall = time.perf_counter() - t0
        rows.append(dict(integrator=name, dt_over_p=None if dt is None else dt / orb.period,
                         de=abs(sim.energy() / e0 - 1.0), wall=wall, steps=int(sim.steps_done)))
    return dict(period=orb.period, rows=rows)


def tasks(ns):
    out = {}
    for v in COURANT_VARIANTS:
        for c in COURANTS:
            out[f"courant-{_slug(v)}-{c:g}"] = (task_courant, (v, c))
    for n in ns:
        out[f"n-{n}"] = (task_n, (n,))
    out["gravity"] = (task_gravity, ())
    for k, ngb in KERNELS:
        out[f"kernel-{k}-{ngb}"] = (task_kernel, (k, ngb))
    for eps in SOFTENINGS:
        out[f"softening-{eps:g}"] = (task_softening, (eps,))
    for th in THETA_RUNS:
        out[f"theta-{th:g}"] = (task_theta, (th,))
    for al in ALPHA_RUNS:
        out[f"alpha-{al:g}"] = (task_alpha, (al,))
    out["orbit"] = (task_orbit, ())
    return out


def _commit() -> str:
    return subprocess.run(["git", "-C", str(ROOT), "rev-parse", "--short", "HEAD"],
                          capture_output=True, text=True).stdout.strip() or "unknown"


def _slug(text: str) -> str:
    return "".join(c if c.isalnum() or c == "." else "_" for c in text)


def _call(fn, args):
    return fn(*args)


def _save(path: Path, result: dict) -> None:
    tmp = path.with_suffix(".tmp")
    tmp.write_text(json.dumps(result, indent=1))
    os.replace(tmp, path)


# ---------------------------------------------------------------------------- the page
def _series(res, variant):
    """The Courant study's runs of one variant, in COURANTS order."""
    return [res[f"courant-{_slug(variant)}-{c:g}"] for c in COURANTS]


def _slope(xs, ys):
    import numpy as np

    return float(np.polyfit(np.log(xs), np.log(ys), 1)[0])


def _fig_courant(res, path):
    import matplotlib
    matplotlib.use("Agg")
    import matplotlib.pyplot as plt

    fig, (a1, a2) = plt.subplots(1, 2, figsize=(10, 4))
    for v in COURANT_VARIANTS:
        r = _series(res, v)
        a1.loglog([x["mean_dt"] for x in r], [x["de"] for x in r], "o-", label=v)
        a2.loglog([x["wall"] for x in r], [x["de"] for x in r], "o-", label=v)
    x0 = res[f"courant-{_slug('direct summation')}-0.1"]
    xs = [x0["mean_dt"] * f for f in (1, 6)]
    a1.loglog(xs, [x0["de"] * (x / xs[0]) ** 2 for x in xs], "k:", label="slope 2")
    a1.set_xlabel(r"mean step $t/n_{\rm steps}$ [$t_{\rm unit}$]")
    a1.set_ylabel(r"max - min of $E$ / $|E_0|$")
    a2.set_xlabel("wall time, one core [s]")
    a1.legend(fontsize=7)
    a1.set_title("thesis scene, N = 1000, t = 0..8", fontsize=9)
    a2.set_title("the same runs against their cost", fontsize=9)
    fig.tight_layout()
    fig.savefig(path, dpi=110)
    plt.close(fig)


def _theta_runs(res):
    """(theta, result) on the encounter at THETA_COURANT, sorted by theta."""
    rows = [(th, res[f"theta-{th:g}"]) for th in THETA_RUNS]
    rows += [(0.25, res[f"courant-{_slug('tree, theta 0.25')}-{THETA_COURANT:g}"]),
             (0.5, res[f"courant-{_slug('tree, theta 0.5')}-{THETA_COURANT:g}"])]
    return sorted(rows)


def _alpha_runs(res):
    """(alpha, result) of the relative criterion on the encounter at THETA_COURANT."""
    rows = [(al, res[f"alpha-{al:g}"]) for al in ALPHA_RUNS]
    rows += [(3e-4, res[f"courant-{_slug(DEFAULT)}-{THETA_COURANT:g}"])]
    return sorted(rows)


def _fig_cost(res, ns, path):
    """The figure to look at first: error against wall time, one curve per knob; and the
    answers of the N study against their cost."""
    import matplotlib
    matplotlib.use("Agg")
    import matplotlib.pyplot as plt

    fig, (ax, bx) = plt.subplots(1, 2, figsize=(11, 4.5))
    for v, mk in ((DEFAULT, "o-"), ("tree, theta 0.5", "D-"), ("tree, theta 0.25", "s-"),
                  ("direct summation", "v-")):
        r = _series(res, v)
        ax.loglog([x["wall"] for x in r], [x["de"] for x in r], mk,
                  label=f"sph.courant {COURANTS[0]:g}..{COURANTS[-1]:g} ({v})")
    r = _theta_runs(res)
    ax.loglog([x["wall"] for _, x in r], [x["de"] for _, x in r], "^-",
              label=f"gravity.theta {r[-1][0]:g}..{r[0][0]:g} (Courant {THETA_COURANT:g})")
    for th, x in r:
        ax.annotate(f"{th:g}", (x["wall"], x["de"]), fontsize=7, xytext=(3, 3),
                    textcoords="offset points")
    ax.set_xlabel("wall time, one core [s]")
    ax.set_ylabel(r"max - min of $E$ / $|E_0|$")
    ax.set_title("thesis scene, N = 1000, t = 0..8", fontsize=9)
    ax.legend(fontsize=7)
    r = [(n, res[f"n-{n}"]) for n in ns if f"n-{n}" in res]
    for key, mk, lab in (("m_bound_bh", "o-", "bound to the BH (incl. swallowed)"),
                         ("m_unbound", "s-", "unbound")):
        ys = [x[key] + (x["m_acc"] if key == "m_bound_bh" else 0.0) for _, x in r]
        bx.semilogx([x["wall"] for _, x in r], ys, mk, label=lab)
    for n, x in r:
        bx.annotate(f"N = {n}", (x["wall"], x["m_unbound"]), fontsize=7, xytext=(3, 3),
                    textcoords="offset points")
    bx.set_xlabel("wall time, one core [s]")
    bx.set_ylabel(r"mass at $t = 20$ [M$_\odot$]")
    bx.set_title("thesis_sink, PK, alpha_E = 100: the answers against N", fontsize=9)
    bx.legend(fontsize=7)
    fig.tight_layout()
    fig.savefig(path, dpi=110)
    plt.close(fig)


def write_page(res: dict, ns, command: str, commit: str, date: str) -> str:
    L = []
    w = L.append
    w("# What accuracy costs in time\n")
    made = sorted({r.get("made", "unknown") for r in res.values()})
    w(f"Generated by `{command}` at {commit} on {date} from its runs, made at "
      f"{', '.join(made)} (commit, date; a rerun keeps the runs it finds in its --out "
      "directory). Every number and figure below comes from those runs; each run one process on one core of the 2-core machine of "
      "docs/performance.md, wall times exclude the star's set-up. Energy error: max - min "
      "of the conserved energy e_tot + e_acc_cum - e_fb_cum over abs(E0), thesis Fig. 3.1's "
      "measure. The tree's E_pot in the diagnostic comes from a walk by "
      "gravity.energy_theta = 0.2 (docs/scenes.md).\n")
    w("![error against wall time](images/accuracy_cost.png)\n")
    # -- courant
    w("## The step: sph.courant\n")
    w("Thesis scene, N = 1000, t = 0..8 (the first periastron). Slope: least squares of "
      "log error against log mean step (second order: 2).\n")
    w("| setting | " + " | ".join(f"C = {c:g}" for c in COURANTS) + " | slope |")
    w("|---|" + "---|" * (len(COURANTS) + 1))
    slopes = {}
    for v in COURANT_VARIANTS:
        r = _series(res, v)
        slopes[v] = _slope([x["mean_dt"] for x in r], [x["de"] for x in r])
        cells = [f"{x['de']:.2e} ({x['steps']} steps, {x['wall']:.0f} s)" for x in r]
        w(f"| {v} | " + " | ".join(cells) + f" | {slopes[v]:.2f} |")
    w("")
    w("![energy error against the step](images/accuracy_courant.png)\n")
    w("## Tree gravity: opening angle and criterion\n")
    g = res["gravity"]
    w(f"The relaxed thesis star (N = {g['n']}, Wendland C4 with 128 neighbours), one "
      "pass: force error |a - a_direct| / |a_direct| per particle, E_pot error, time of a "
      "walk (median of 3, one core).\n")
    w("| setting | time per walk | median force error | 99th percentile | E_pot error |")
    w("|---|---|---|---|---|")
    for r in g["rows"]:
        # the relative criterion's walks are capped by the angle 0.5, as in a run
        name = r["setting"] + (" within theta 0.5" if r["setting"].startswith("relative")
                               else "")
        w(f"| {name} | {r['time'] * 1e3:.0f} ms | {r['median']:.1e} | "
          f"{r['p99']:.1e} | {r['de_pot']:.1e} |")
    w("")
    w(f"The same settings on the encounter (thesis scene, N = 1000, t = 0..8, sph.courant "
      f"{THETA_COURANT:g}, where the step's own error is smallest):\n")
    w("| gravity.opening | setting | energy error | steps | wall |")
    w("|---|---|---|---|---|")
    for th, r in _theta_runs(res):
        w(f"| geometric | theta {th:g} | {r['de']:.2e} | {r['steps']} | {r['wall']:.0f} s |")
    for al, r in _alpha_runs(res):
        w(f"| relative | alpha {al:g} | {r['de']:.2e} | {r['steps']} | {r['wall']:.0f} s |")
    w("")
    w("## Resolution: N\n")
    w("thesis_sink.toml with the PK feedback at alpha_E = 100, t = 0..20 (the first "
      "periastron and the gas it captures): the answers users read, at t = 20 "
      "(m_bound_bh without the gas the sink swallowed, m_acc_cum). The default run stops at "
      "N = 1e4 to stay within ~25 minutes; N = 3e4 (~1 h on one core) is added by "
      "`--ns 1000,3000,10000,30000`.\n")
    w("| N | m_bound_bh | m_unbound | min sep_core | peak edot_fb | peak n_fb | m_acc_cum | "
      "energy error | steps | wall |")
    w("|---|---|---|---|---|---|---|---|---|---|")
    for n in ns:
        r = res.get(f"n-{n}")
        if r is None:
            continue
        w(f"| {n} | {r['m_bound_bh']:.3f} | {r['m_unbound']:.3f} | {r['sep_min']:.3f} | "
          f"{r['edot_fb_max']:.3e} | {r['n_fb_max']} | {r['m_acc']:.3f} | {r['de']:.2e} | "
          f"{r['steps']} | {r['wall']:.0f} s |")
    w("")
    w("## Kernel and neighbour number\n")
    w("Sod tube (data/scenes/sod.toml, resolution 32, t = 0.2): L1 density error against "
      "the exact solution over -0.4 < x < 0.4.\n")
    w("| kernel | neighbours | N | L1 | steps | wall |")
    w("|---|---|---|---|---|---|")
    for k, ngb in KERNELS:
        r = res[f"kernel-{k}-{ngb}"]
        w(f"| {k} | {ngb} | {r['n']} | {r['l1']:.4f} | {r['steps']} | {r['wall']:.1f} s |")
    w("")
    w("## The BH's softening\n")
    w("Thesis scene, N = 1000, t = 0..20 (the softening acts on the gas the BH captures at "
      "the first periastron), default gravity and Courant.\n")
    w("| bh.softening | energy error | steps | wall | m_bound_bh at t = 20 | m_unbound |")
    w("|---|---|---|---|---|---|")
    for e in SOFTENINGS:
        r = res[f"softening-{e:g}"]
        w(f"| {e:g} | {r['de']:.2e} | {r['steps']} | {r['wall']:.0f} s | "
          f"{r['m_bound_bh']:.3f} | {r['m_unbound']:.3f} |")
    w("")
    w("## Point masses: REBOUND's integrators\n")
    o = res["orbit"]
    w(f"The thesis orbit (15 + 8 Msun, periastron 3.9, a = 20 Rsun, period "
      f"{o['period']:.1f} t_unit) with a {COMPANION_MASS:g} Msun companion on a circular "
      f"orbit {COMPANION_R:g} Rsun from the pair (two bodies alone are solved exactly by "
      "WHFast's Kepler step), 10 periods of the pair.\n")
    w("| integrator | dt / period | relative energy error | steps | wall |")
    w("|---|---|---|---|---|")
    for r in o["rows"]:
        dt = "adaptive" if r["dt_over_p"] is None else f"{r['dt_over_p']:g}"
        w(f"| {r['integrator']} | {dt} | {r['de']:.1e} | {r['steps']} | "
          f"{r['wall'] * 1e3:.1f} ms |")
    w("")
    L.append(recommendations(res, slopes))
    return "\n".join(L) + "\n"


def recommendations(res, slopes) -> str:
    d = lambda v, c: res[f"courant-{_slug(v)}-{c:g}"]
    t5, t25 = "tree, theta 0.5", "tree, theta 0.25"
    q, p, c = d(DEFAULT, 0.3), d(DEFAULT, 0.2), d(DEFAULT, 0.1)
    walk = {r["setting"]: r["time"] for r in res["gravity"]["rows"]}
    n = res["gravity"]["n"]
    cost = walk["relative, alpha 0.0003"] / walk["theta 0.5"]
    cost25 = walk["theta 0.25"] / walk["theta 0.5"]
    return "\n".join([
        "## Which setting for which use\n",
        "From the tables above (N = 1000, t = 0..8; at N = 1000 the walk is near-direct "
        "whatever the criterion, so it costs little there; at N = "
        f"{n} a walk by the default relative criterion takes {cost:.2f}x one at theta 0.5, "
        f"and one at theta 0.25 {cost25:.2f}x):\n",
        "| use | setting | energy error | wall |",
        "|---|---|---|---|",
        f"| quick look | defaults (Courant 0.3, relative alpha 3e-4) | {q['de']:.1e} | "
        f"{q['wall']:.0f} s |",
        f"| production (energetics, feedback ledgers) | sph.courant = 0.2 | {p['de']:.1e} | "
        f"{p['wall']:.0f} s |",
        f"| convergence check | sph.courant = 0.1 | {c['de']:.1e} | {c['wall']:.0f} s |",
        "",
        f"The default tree's error falls with the step (slope {slopes[DEFAULT]:.2f}, direct "
        f"summation's {slopes['direct summation']:.2f}). By the opening angle, theta 0.5 "
        f"has a floor (slope {slopes[t5]:.2f}): the work done by the tree's force error, "
        "which no step moves (`python benchmarks/accuracy/tree_work.py` integrates it; "
        "docs/log/2026-12-17-energy-floor.md); theta 0.25 removes it (slope "
        f"{slopes[t25]:.2f}) at {cost25:.2f}x the walk.",
        ""])


def main():
    ap = argparse.ArgumentParser(description=__doc__.split("\n")[0])
    ap.add_argument("--workers", type=int, default=2)
    ap.add_argument("--out", type=Path, default=ROOT / "runs" / "accuracy")
    ap.add_argument("--ns", default="1000,3000,10000")
    ap.add_argument("--fresh", action="store_true")
    a = ap.parse_args()
    ns = [int(x) for x in a.ns.split(",")]
    a.out.mkdir(parents=True, exist_ok=True)
    todo = tasks(ns)
    res = {}
    for name in todo:
        f = a.out / f"{name}.json"
        if f.exists() and not a.fresh:
            res[name] = json.loads(f.read_text())
    missing = [k for k in todo if k not in res]
    # the longest first, so the pool ends together
    missing.sort(key=lambda k: (not k.startswith("n-"), k))
    missing.sort(key=lambda k: -int(k[2:]) if k.startswith("n-") else 0)
    t0 = time.perf_counter()
    failed = []
    made = f"{_commit()} {time.strftime('%Y-%m-%d')}"
    if missing:
        with ProcessPoolExecutor(a.workers, mp_context=multiprocessing.get_context("spawn"),
                                 initializer=_init_worker) as pool:
            futs = {pool.submit(_call, *todo[k]): k for k in missing}
            for fut in as_completed(futs):
                k = futs[fut]
                try:
                    res[k] = fut.result()
                except Exception as exc:          # the others go on; a rerun retries it
                    failed.append(k)
                    print(f"{k}: failed: {exc!r}", flush=True)
                    continue
                res[k]["made"] = made
                _save(a.out / f"{k}.json", res[k])
                print(f"{k}: done ({time.perf_counter() - t0:.0f} s)", flush=True)
    if failed:
        print(f"error: {len(failed)} task(s) failed ({', '.join(failed)}); the page is not "
              "written", file=sys.stderr)
        return 1
    IMAGES.mkdir(parents=True, exist_ok=True)
    _fig_courant(res, IMAGES / "accuracy_courant.png")
    _fig_cost(res, ns, IMAGES / "accuracy_cost.png")
    commit = _commit()
    command = "python benchmarks/accuracy_cost.py" + (f" --ns {a.ns}" if a.ns != "1000,3000,10000"
                                                      else "")
    page = write_page(res, ns, command, commit, time.strftime("%Y-%m-%d"))
    tmp = DOC.with_suffix(".tmp")
    tmp.write_text(page)
    os.replace(tmp, DOC)
    print(f"wrote {DOC.relative_to(ROOT)} ({time.perf_counter() - t0:.0f} s)")


if __name__ == "__main__":
    sys.exit(main())

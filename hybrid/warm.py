"""Compile the numba kernels ahead of the runs that use them.

Every kernel is compiled with ``cache=True``: the first process that calls it compiles it
(1-50 s each, ~2 min for the thesis scene's set on one core, 2026-12-17) and writes the
machine code next to the source; later processes load it in well under a second. A
parameter sweep, a test suite or a batch of cluster jobs that starts many processes at once
on a fresh install would have each of them compile the same kernels side by side. These
functions compile them once first, so that the processes that follow load them:

* ``warm_scenes(scenes)``: each distinct stage list of the given scenes, on a small
  unrelaxed copy (two steps, no output); what ``hybrid.sweep`` calls before its members
  fan out.
* ``warm_all(processes)``: every kernel the shipped scenes (data/scenes) use, with every
  accretion model, the sink and the relaxation, split over ``processes`` spawned processes:
  first the thesis scene (the SPH kernels) in one and the gravity kernels in another (the
  two families that take most of the time, so that no process compiles them twice), then
  the other scenes shared out among them (each loading what is compiled). What the test suite's controller runs
  before its workers start (tests/conftest.py).

Nothing here changes a result: a kernel compiled here is the one a run would compile.
"""
from __future__ import annotations

import os
import tempfile
import time
from concurrent.futures import ProcessPoolExecutor, wait
from multiprocessing import get_context
from pathlib import Path
from typing import Iterable, Sequence

import numpy as np

__all__ = ["warm_scenes", "warm_all", "shipped_variants"]

SCENES = Path(__file__).resolve().parent.parent / "data" / "scenes"

# Small copies: enough particles for the neighbour number of the shipped kernels (128)
_N_SMALL = 300
_TEST_PROBLEMS = {"sedov": ("initial.resolution=12",), "sod": ("initial.resolution=48",),
                  "evrard": (f"initial.n_particles={_N_SMALL}",)}


def warm_scenes(scenes: Iterable) -> None:
    """Compile each distinct stage list's kernels once here (numba's cache), on a small
    unrelaxed copy of each scene, two steps without output; a scene that fails to build or
    step is passed over (its own run will report why)."""
    from hybrid.driver import Simulation
    from hybrid.pipeline import build_stages

    seen = set()
    for scene in scenes:
        if scene.star is None or scene.star.point_mass or scene.sph is None:
            continue            # no SPH: nothing numba compiles that is worth the warm-up
        sig = tuple(type(s).__name__ for s in build_stages(scene))
        if sig in seen:
            continue
        seen.add(sig)
        n = max(min(scene.star.n_particles, _N_SMALL), 2 * scene.sph.n_neighbours)
        try:
            small = scene.with_overrides([f"star.n_particles={n}", "star.relax=false",
                                          "run.dt_floor=0"])
            sim = Simulation(small)
            sim.step()
            sim.step()
        except Exception:
            pass    # the run itself will meet (and report) whatever stopped this


def shipped_variants() -> list[tuple[str, tuple[str, ...]]]:
    """(scene file, overrides) for a small copy of each shipped scene and of the thesis
    scene with each accretion model, plus a short relaxation: the stage lists the shipped
    scenes and their documented options use."""
    from hybrid.bh.feedback import MODELS

    small = (f"star.n_particles={_N_SMALL}", "star.relax=false", "run.t_end=0.05")
    out = [(str(SCENES / "thesis.toml"), small)]
    # the BH inside the star from the first step: the Bridge's fast particles (the subset
    # forces), the BH layer's rates and the sink's swallowing
    close = small[:2] + ("orbit.periastron=1.0", "orbit.separation=5.0", "run.t_end=0.1")
    out += [(str(SCENES / f), close) for f in ("thesis.toml", "thesis_starsmasher.toml",
                                                "thesis_sink.toml")]
    for path in sorted(SCENES.glob("*.toml")):
        if path.stem in _TEST_PROBLEMS:
            out.append((str(path), _TEST_PROBLEMS[path.stem] + ("run.t_end=0.001",)))
        elif path.stem not in ("orbit", "thesis"):
            out.append((str(path), small))
    for model in sorted(MODELS):
        if model != "none":
            out.append((str(SCENES / "thesis.toml"), small + (f"accretion.model={model!r}",)))
            out.append((str(SCENES / "thesis_sink.toml"),
                        small + (f"accretion.model={model!r}",)))
    # the relaxation's own steps (a short one: the kernels, not the star, are the point)
    out.append((str(SCENES / "star.toml"),
                (f"star.n_particles={_N_SMALL}", "star.relax=true", "star.relax_time_tdyn=0.2",
                 "run.t_end=0.05")))
    return out


def _run_variant(path: str, overrides: Sequence[str]) -> None:
    from hybrid.driver import Simulation
    from hybrid.scene import Scene

    try:
        Simulation(Scene.from_toml(path, list(overrides))).run()
    except Exception:
        pass


def _warm_gravity() -> None:
    """The gravity kernels, called as the stages call them (float64 C arrays; the pair lists
    int32): the tree walk with and without pair lists, the point masses' forces and steps,
    direct summation."""
    from hybrid.gravity.direct import direct_gravity
    from hybrid.gravity.point_mass import point_mass_forces, point_mass_timesteps
    from hybrid.gravity.tree import tree_gravity
    from hybrid.tree.kdtree import build_tree

    rng = np.random.default_rng(1)
    n = _N_SMALL
    pos = rng.standard_normal((n, 3))
    vel = rng.standard_normal((n, 3))
    mass, h = np.full(n, 1.0 / n), np.full(n, 0.3)
    tree = build_tree(pos)
    rows, count = np.zeros((n, 8), np.int32), np.zeros(n, np.int32)
    kid = 0   # an argument of the kernels: one compilation serves every kernel
    tree_gravity(tree, pos, mass, h, kid, 0.5, True, pairs=(rows, count))
    tree_gravity(tree, pos, mass, h, kid, 0.5, True)
    direct_gravity(pos, mass, h, kid)
    pm_pos, pm_vel = np.zeros((1, 3)), np.zeros((1, 3))
    pm_mass, pm_soft = np.ones(1), np.full(1, 0.1)
    acc = np.zeros((n, 3))
    point_mass_forces(pos, mass, pm_pos, pm_mass, pm_soft, kid, acc)
    point_mass_forces(pos, mass, pm_pos, pm_mass, pm_soft, kid, acc, h=h)
    point_mass_timesteps(pos, vel, pm_pos, pm_vel, pm_mass, pm_soft, kid)


def _gravity_then(path: str, overrides: Sequence[str]) -> None:
    _warm_gravity()
    _warm_subset()
    _run_variant(path, overrides)


def _warm_subset() -> None:
    """The Bridge's subset passes (the fast particles' hydro and near self-gravity), called
    as hybrid.sph.hydro and hybrid.gravity.self_gravity call them, on a random cloud with
    made-up gas fields (no SPH pass here: the other process is compiling those)."""
    from hybrid.gravity.near import subset_near_gravity
    from hybrid.sph.forces import hydro_subset_forces
    from hybrid.tree.kdtree import build_tree

    rng = np.random.default_rng(2)
    n = _N_SMALL
    pos = rng.standard_normal((n, 3))
    vel = rng.standard_normal((n, 3))
    mass, h = np.full(n, 1.0 / n), np.full(n, 0.3)
    one, zero = np.ones(n), np.zeros(n)
    tree = build_tree(pos)
    members = np.arange(0, n, 7)
    acc, du, vsig = np.zeros((n, 3)), np.zeros(n), np.zeros(n)
    for zeta in (None, zero):
        hydro_subset_forces(tree, members, pos, vel, mass, h, one, one, one, one, zero, zero,
                            np.zeros(3), 0, 1.0, 2.0, True, 0, acc, du, vsig, zeta=zeta)
    subset_near_gravity(tree, members, np.full(n, 0.5), pos, mass, h, 0, acc)


def _child_init(cache: str) -> None:
    # relaxed stars of the warm-up go to a scratch cache of their own, never the caller's
    os.environ["HYBRID_CACHE"] = cache
    os.environ.setdefault("NUMBA_NUM_THREADS", "1")


def warm_all(processes: int = 2) -> float:
    """Compile every kernel of the shipped scenes (module docstring) in ``processes`` spawned
    processes (numba's threading layer does not survive a fork). Returns the wall time (s)."""
    t0 = time.perf_counter()
    variants = shipped_variants()
    with tempfile.TemporaryDirectory(prefix="hybrid-warm-") as cache, \
            ProcessPoolExecutor(max(1, processes), mp_context=get_context("spawn"),
                                initializer=_child_init, initargs=(cache,)) as pool:
        # the thesis scene compiles the SPH kernels (density first, the longest) while the
        # other process compiles the gravity kernels and then, the SPH passes compiled by
        # then, the close encounter's own (the Bridge's subset forces); whichever is free
        # first takes the next variant, which by then mostly loads what these compiled
        futures = [pool.submit(_run_variant, *variants[0]),
                   pool.submit(_gravity_then, *variants[1])]
        futures += [pool.submit(_run_variant, p, o) for p, o in variants[2:]]
        wait(futures)
    return time.perf_counter() - t0

"""Parameter sweeps: a grid over scene keys, one resolved scene per member, each member a
normal run directory, run by local processes or on a Dask cluster.

    hybrid sweep SCENE.toml --grid orbit.periastron=2,3,3.9,5 --grid bh.mass=5:50:4 \\
        --out DIR [--zip] [--executor processes|dask] [--workers N] [--scheduler ADDRESS]

    rows = hybrid.sweep("data/scenes/orbit.toml", {"orbit.periastron": [2, 3, 3.9, 5],
                        "bh.mass": "5:50:4log"}, out="runs/sweep")

Axes (any scene key): a list ``v1,v2,...`` (each value as ``--set`` reads it: numbers,
booleans, words), a linear range ``a:b:n`` (n values from a to b, both included) or a
logarithmic one ``a:b:nlog``, their values rounded to 6 significant digits. The members are the product of the axes, or with ``zip`` the
axes taken side by side (all of one length).

Layout: ``DIR/runs/<name>/`` is each member's run directory (DESIGN.md), its resolved
``scene.toml`` written before anything runs; ``DIR/results.csv`` one row per member
(RESULT_COLUMNS: its parameters, status ``ok`` / ``failed`` / ``incomplete`` / ``invalid``
with the one-line error, wall time and the outcome, every figure read from the member's
files by member_metrics), rewritten atomically as members finish; ``DIR/sweep.json`` the
sweep's definition.

Every member is validated first: a grid that does not parse, or a member whose scene does
not validate (say a separation inside the periastron), is reported before anything is
written (SweepError; ``skip_invalid`` records such members as ``invalid`` and runs the
others). A rerun reads the finished members, resumes the unfinished ones from their
checkpoints (Simulation.from_checkpoint; run.t_end and the output intervals may change)
and starts the rest; a member that fails is recorded and the others go on; Ctrl-C leaves a
resumable sweep.

Executors: ``processes`` (concurrent.futures with the spawn start method: numba's
threading layer does not survive a fork) or ``dask`` (dask.distributed: a LocalCluster on
127.0.0.1, or the cluster at ``scheduler``, e.g. one started by dask-jobqueue,
docs/sweeps.md). Local workers share the cores: NUMBA_NUM_THREADS = cores / workers. The
kernels a member uses are compiled once in this process (numba's cache) before the members
fan out, so the workers load them rather than each compiling them at once.
"""
from __future__ import annotations

import csv
import hashlib
import io
import itertools
import json
import math
import os
import re
import time
from dataclasses import dataclass
from pathlib import Path
from typing import Callable, Mapping, Sequence

import numpy as np

__all__ = ["sweep", "SweepError", "parse_axis", "plan_members", "member_metrics",
           "RESULT_COLUMNS", "METRICS", "read_results", "available_cores"]

#: the outcome of each member in results.csv (after name, the parameters, status and error)
METRICS = ("wall_s", "t_reached", "steps", "t_peri_first", "sep_min_first", "beta",
           "mdot_bh_peak", "mdot_bh_mean", "edot_fb_peak", "e_fb_cum", "m_bound_bh", "m_bound_star",
           "m_unbound", "energy_error")
RESULT_COLUMNS = ("name", "status", "error") + METRICS
STATUSES = ("ok", "failed", "incomplete", "invalid")
EXECUTORS = ("processes", "dask")


class SweepError(ValueError):
    """A sweep that cannot start (a bad axis, an invalid member, a directory holding
    another sweep); nothing has been written."""


# ------------------------------------------------------------------------------------------
# the grid
# ------------------------------------------------------------------------------------------
_RANGE = re.compile(r"^\s*([^:]+):([^:]+):\s*(\d+)\s*(log)?\s*$")


def _number_text(x: float) -> str:
    """A range's value as --set text: the shortest repr that reads back to x."""
    x = float(f"{float(x):.6g}")
    return str(int(x)) if x.is_integer() and abs(x) < 1e15 else repr(x)


def parse_axis(text: str) -> tuple[str, list[str]]:
    """``key=v1,v2,...``, ``key=a:b:n`` or ``key=a:b:nlog`` -> (key, the values as text)."""
    if "=" not in text:
        raise SweepError(f"--grid {text!r}: give section.key=values (a list v1,v2,... or a "
                         "range a:b:n, a:b:nlog)")
    key, spec = (s.strip() for s in text.split("=", 1))
    return key, axis_values(key, spec)


def axis_values(key: str, spec) -> list[str]:
    """The values of the axis ``key`` from a spec: a list/tuple, or text as parse_axis."""
    if key.count(".") != 1:
        raise SweepError(f"{key}: an axis must be a scene key section.key")
    if isinstance(spec, (list, tuple, np.ndarray)):
        values = [v if isinstance(v, str) else _value_text(v) for v in spec]
    else:
        spec = str(spec)
        m = _RANGE.match(spec)
        if m:
            try:
                a, b = float(m.group(1)), float(m.group(2))
            except ValueError:
                raise SweepError(f"{key}: range {spec!r}: the ends must be numbers") from None
            n = int(m.group(3))
            if n < 1 or not (math.isfinite(a) and math.isfinite(b)):
                raise SweepError(f"{key}: range {spec!r}: give finite ends and n >= 1")
            if m.group(4):
                if a <= 0 or b <= 0:
                    raise SweepError(f"{key}: log range {spec!r}: both ends must be > 0")
                xs = np.geomspace(a, b, n) if n > 1 else np.array([a])
            else:
                xs = np.linspace(a, b, n) if n > 1 else np.array([a])
            values = [_number_text(x) for x in xs]     # to 6 significant digits
        else:
            values = [v.strip() for v in spec.split(",")]
    if not values or any(v == "" for v in values):
        raise SweepError(f"{key}: no values, or an empty one, in {spec!r}")
    if len(set(values)) != len(values):
        raise SweepError(f"{key}: a value repeats in {spec!r}")
    return values


def _value_text(v) -> str:
    if isinstance(v, bool):
        return "true" if v else "false"
    if isinstance(v, (int, np.integer)):
        return str(int(v))
    if isinstance(v, (float, np.floating)):
        return _number_text(v)
    return str(v)


@dataclass(frozen=True)
class Member:
    """One point of the grid: its directory name and its (key, value text) pairs."""

    name: str
    params: tuple[tuple[str, str], ...]

    @property
    def overrides(self) -> list[str]:
        return [f"{k}={v}" for k, v in self.params]


def _safe(text: str) -> str:
    return re.sub(r"[^A-Za-z0-9.+-]", "_", text)


def _member_name(params) -> str:
    """DIR/runs/<name>: the parameters, readable, the same whatever else the grid holds
    (so a grown grid finds its finished members); a hash where the text had to change."""
    raw = "__".join(f"{k}={v}" for k, v in params)
    name = "__".join(f"{_safe(k)}_{_safe(v)}" for k, v in params)
    if len(name) > 120 or any(_safe(v) != v for _, v in params):
        name = name[:100] + "_" + hashlib.sha256(raw.encode()).hexdigest()[:8]
    return name


def grid_members(axes: Sequence[tuple[str, list[str]]], zip_axes: bool = False) -> list[Member]:
    """The members of the axes: their product, or with ``zip_axes`` side by side."""
    keys = [k for k, _ in axes]
    if len(set(keys)) != len(keys):
        raise SweepError(f"an axis is given twice ({', '.join(keys)})")
    if not axes:
        raise SweepError("no axes: give at least one --grid section.key=values")
    if zip_axes:
        lengths = {len(v) for _, v in axes}
        if len(lengths) != 1:
            raise SweepError("--zip: the axes must have one length (got "
                             + ", ".join(f"{k}: {len(v)}" for k, v in axes) + ")")
        combos = list(zip(*[v for _, v in axes]))
    else:
        combos = list(itertools.product(*[v for _, v in axes]))
    members = []
    for combo in combos:
        params = tuple(zip(keys, combo))
        members.append(Member(_member_name(params), params))
    return members


def plan_members(scene_path, axes, zip_axes: bool = False, overrides: Sequence[str] = ()):
    """(members with their validated scenes, invalid members with their errors, the
    scenes' notices, e.g. a profile fallback, each once). Each
    member is the scene file with ``overrides`` and then its own values, validated as a
    whole (the file alone may not be a valid scene: its separation inside a periastron
    that every member sets, say). A key that does not exist is the sweep's error."""
    import warnings

    from hybrid.scene import Scene, SceneError

    valid, invalid = [], []
    notices = set()
    for m in grid_members(axes, zip_axes):
        try:
            with warnings.catch_warnings():
                warnings.simplefilter("ignore", UserWarning)
                scene = Scene.from_toml(scene_path, list(overrides) + m.overrides)
            valid.append((m, scene))
            notices.update(scene.notices)
        except SceneError as exc:
            if exc.key == "scene" or "unknown" in str(exc):
                raise SweepError(str(exc)) from None     # no member could be valid
            invalid.append((m, str(exc)))
    return valid, invalid, sorted(notices)


# ------------------------------------------------------------------------------------------
# one member
# ------------------------------------------------------------------------------------------
def member_state(run_dir: Path, scene) -> str:
    """"ok" (reached run.t_end), "incomplete" (a checkpoint to resume from) or "new"."""
    from hybrid.io.diagnostics import read_diagnostics

    diag = run_dir / "diagnostics.csv"
    if diag.is_file() and diag.stat().st_size:
        try:
            d = read_diagnostics(diag)
        except ValueError:
            d = None
        # a run that stopped early (a crash) has no row at t_end
        if d is not None and d["t"].size and d["t"][-1] >= scene.run.t_end * (1 - 1e-12):
            return "ok"
    if (run_dir / "checkpoint.h5").is_file():
        return "incomplete"
    return "new"


def run_member(run_dir: str, threads: int | None = None) -> tuple[str, str]:
    """Run (or resume) the member in ``run_dir`` from its scene.toml; (status, error).
    The task the executors run, in a worker process: everything it needs is in the run
    directory, and its outcome is read back from there (member_metrics)."""
    if threads:
        import numba

        numba.set_num_threads(max(1, min(int(threads), numba.config.NUMBA_NUM_THREADS)))
    import warnings

    from hybrid.driver import Simulation
    from hybrid.scene import RESUME_KEYS, Scene

    run_dir = Path(run_dir)
    try:
        with warnings.catch_warnings():
            warnings.simplefilter("ignore", UserWarning)   # notices were given at planning
            scene = Scene.from_toml(run_dir / "scene.toml")
            state = member_state(run_dir, scene)
            if state == "ok":
                return "ok", ""
            if state == "incomplete":
                values = scene.to_dict()
                sets = [f"{k}={_value_text(values[k.split('.')[0]][k.split('.')[1]])}"
                        for k in RESUME_KEYS]
                try:
                    sim = Simulation.from_checkpoint(run_dir / "checkpoint.h5", sets)
                except (OSError, ValueError, KeyError):
                    # a checkpoint this version cannot read, or of another scene: start over
                    sim = Simulation(scene, run_dir, overwrite=True)
            else:
                sim = Simulation(scene, run_dir, overwrite=True)
            sim.run()
    except KeyboardInterrupt:
        return "incomplete", "interrupted"
    except Exception as exc:            # recorded; the other members go on
        msg = " ".join(str(exc).split()) or type(exc).__name__
        return "failed", f"{type(exc).__name__}: {msg}"
    return "ok", ""


def _first_minimum(t, sep):
    """(time, value) of the first local minimum of sep(t), refined by the parabola through
    it and its two neighbours; (nan, nan) if there is none yet."""
    for i in range(1, len(sep) - 1):
        if sep[i] < sep[i - 1] and sep[i] <= sep[i + 1]:
            t0, t1, t2 = t[i - 1:i + 2]
            s0, s1, s2 = sep[i - 1:i + 2]
            # vertex of the quadratic through the three samples (spacing may differ)
            d01, d12 = (s1 - s0) / (t1 - t0), (s2 - s1) / (t2 - t1)
            c = (d12 - d01) / (t2 - t0)
            if c <= 0:
                return float(t1), float(s1)
            tv = 0.5 * (t0 + t1) - d01 / (2 * c)
            sv = s1 + d01 * (tv - t1) + c * (tv - t0) * (tv - t1)
            return float(tv), float(sv)
    return math.nan, math.nan


def member_metrics(run_dir: str | Path) -> dict:
    """The outcome of the run in ``run_dir``, from its files (METRICS; nan where the run
    has none): t_reached and steps; the first periastron (t_peri_first, sep_min_first: the
    first minimum of sep_core, refined between the diagnostics rows by a parabola); beta =
    r_t / q (Hills 1975: r_t = R* (M_BH / M*)^(1/3)); mdot_bh peak and time mean, edot_fb's
    peak; at the end e_fb_cum and the bound-mass split; energy_error = max |E / E(0) - 1| of
    E = e_tot + e_acc_cum - e_fb_cum; wall_s from the checkpoint."""
    import h5py

    from hybrid.analysis.diagnostics import conserved_energy
    from hybrid.io.diagnostics import read_diagnostics
    from hybrid.orbit import penetration_factor
    from hybrid.scene import Scene

    run_dir = Path(run_dir)
    out = {k: math.nan for k in METRICS}
    scene = Scene.from_toml(run_dir / "scene.toml")
    if scene.orbit is not None and scene.star is not None and scene.bh is not None:
        out["beta"] = penetration_factor(scene.orbit.periastron, scene.star.radius,
                                         scene.star.mass, scene.bh.mass)
    ckpt = run_dir / "checkpoint.h5"
    if ckpt.is_file():
        try:
            with h5py.File(ckpt, "r") as f:
                out["wall_s"] = float(json.loads(f["run"].attrs["extra_json"])
                                      .get("wall_s", math.nan))
        except (OSError, KeyError, ValueError):
            pass
    diag = run_dir / "diagnostics.csv"
    if not (diag.is_file() and diag.stat().st_size):
        return out
    d = read_diagnostics(diag)
    t = d["t"]
    if not t.size:
        return out
    out.update(t_reached=float(t[-1]), steps=float(d["steps"][-1]))
    if "sep_core" in d and t.size >= 3:
        out["t_peri_first"], out["sep_min_first"] = _first_minimum(t, d["sep_core"])
    mdot = d.get("mdot_bh")
    if mdot is not None:
        out["mdot_bh_peak"] = float(mdot.max())
        span = t[-1] - t[0]
        # the time mean by the trapezoid rule (rows are not evenly spaced at the end)
        area = float(np.sum(0.5 * (mdot[1:] + mdot[:-1]) * np.diff(t)))
        out["mdot_bh_mean"] = area / span if span > 0 else float(mdot[0])
    if "edot_fb" in d:
        out["edot_fb_peak"] = float(d["edot_fb"].max())
    for k in ("e_fb_cum", "m_bound_bh", "m_bound_star", "m_unbound"):
        if k in d:
            out[k] = float(d[k][-1])
    e = conserved_energy(d)
    if e[0] != 0:
        out["energy_error"] = float(np.max(np.abs(e / e[0] - 1.0)))
    return out


# ------------------------------------------------------------------------------------------
# the results table
# ------------------------------------------------------------------------------------------
def _format(v) -> str:
    if isinstance(v, float):
        return "nan" if math.isnan(v) else repr(v)
    return str(v)


def _write_results(path: Path, keys, rows) -> None:
    from hybrid.io.atomic import atomic_write_text

    buf = io.StringIO()
    w = csv.writer(buf, lineterminator="\n")
    w.writerow(["name", *keys, *RESULT_COLUMNS[1:]])
    for r in rows:
        w.writerow([r["name"], *[r[k] for k in keys], *[_format(r[c]) for c in RESULT_COLUMNS[1:]]])
    atomic_write_text(path, buf.getvalue())


def read_results(path: str | Path) -> list[dict]:
    """DIR/results.csv as a list of rows (METRICS as floats, the rest as text)."""
    with open(path, newline="") as fh:
        rows = list(csv.DictReader(fh))
    for r in rows:
        for k in METRICS:
            r[k] = float(r[k])
    return rows


# ------------------------------------------------------------------------------------------
# executors
# ------------------------------------------------------------------------------------------
def available_cores() -> int:
    """The cores this process may run on (its affinity mask where the OS has one)."""
    try:
        return len(os.sched_getaffinity(0))
    except AttributeError:          # not on Linux
        return os.cpu_count() or 1


def _worker_init(threads: int) -> None:
    os.environ["NUMBA_NUM_THREADS"] = str(threads)


class _Processes:
    """Local worker processes, spawn start method (a forked child of a process that has
    run numba's threading layer dies in its first parallel call)."""

    def __init__(self, workers: int, threads: int):
        import multiprocessing
        from concurrent.futures import ProcessPoolExecutor

        self.threads = threads
        self.pool = ProcessPoolExecutor(max_workers=workers,
                                        mp_context=multiprocessing.get_context("spawn"),
                                        initializer=_worker_init, initargs=(threads,))

    def submit(self, run_dir: str):
        return self.pool.submit(run_member, run_dir, self.threads)

    def as_completed(self, futures):
        from concurrent.futures import as_completed

        return as_completed(futures)

    def close(self, cancel: bool = False) -> None:
        if cancel:
            # the running members are stopped where they are (each leaves its checkpoint)
            for p in list(getattr(self.pool, "_processes", {}).values()):
                p.terminate()
        self.pool.shutdown(wait=True, cancel_futures=cancel)


class _Dask:
    """dask.distributed: a LocalCluster of ``workers`` single-threaded worker processes on
    127.0.0.1 (numba gets cores / workers threads in each), or the cluster at ``scheduler``
    (its workers keep their own thread settings)."""

    def __init__(self, workers: int, threads: int, scheduler: str | None):
        try:
            from distributed import Client, LocalCluster
        except ImportError:
            raise SweepError("--executor dask needs dask.distributed: pip install "
                             "'hybrid[sweep]'") from None
        self.cluster = None
        if scheduler:
            self.client = Client(scheduler)
            self.threads = None
        else:
            self.cluster = LocalCluster(n_workers=workers, threads_per_worker=1,
                                        processes=True, host="127.0.0.1",
                                        dashboard_address=None,
                                        env={"NUMBA_NUM_THREADS": str(threads)})
            self.client = Client(self.cluster)
            self.threads = threads

    def submit(self, run_dir: str):
        # pure=False: a member resumed later is a new task, not a cached result
        return self.client.submit(run_member, run_dir, self.threads, pure=False)

    def as_completed(self, futures):
        from distributed import as_completed

        return as_completed(futures)

    def close(self, cancel: bool = False) -> None:
        self.client.close()
        if self.cluster is not None:
            self.cluster.close()


# ------------------------------------------------------------------------------------------
# the sweep
# ------------------------------------------------------------------------------------------
def _axes(grid) -> list[tuple[str, list[str]]]:
    if isinstance(grid, Mapping):
        return [(k, axis_values(k, v)) for k, v in grid.items()]
    return [parse_axis(g) if isinstance(g, str) else (g[0], axis_values(g[0], g[1]))
            for g in grid]


def sweep(scene: str | os.PathLike, grid, out: str | os.PathLike, *, zip: bool = False,
          overrides: Sequence[str] = (), executor: str = "processes",
          workers: int | None = None, scheduler: str | None = None,
          skip_invalid: bool = False, warm: bool = True,
          progress: Callable[[str], None] | None = print) -> list[dict]:
    """Run every member of ``grid`` over ``scene`` (a TOML path) into ``out``; the rows of
    DIR/results.csv (module docstring). ``grid``: {key: values} or a list of
    ``key=values`` texts; ``overrides`` apply to every member before its own values."""
    from hybrid.analysis.summary import format_duration
    from hybrid.scene import Scene

    if executor not in EXECUTORS:
        raise SweepError(f"--executor: got {executor!r}; choose {' or '.join(EXECUTORS)}")
    if workers is not None and (int(workers) != workers or workers < 1):
        raise SweepError(f"--workers: got {workers!r}; give a whole number >= 1")
    if scheduler and executor != "dask":
        raise SweepError("--scheduler: only with --executor dask")
    axes = _axes(grid)
    valid, invalid, notices = plan_members(scene, axes, zip, overrides)
    if invalid and not skip_invalid:
        lines = [f"{m.name}: {err}" for m, err in invalid]
        raise SweepError(f"{len(invalid)} of {len(valid) + len(invalid)} members do not "
                         "validate (nothing was written; skip_invalid / --skip-invalid runs "
                         "the others): " + "; ".join(lines))
    # absolute: a worker of a batch cluster runs its member where its own working folder is
    out = Path(out).resolve()
    keys = [k for k, _ in axes]
    definition = {"scene": str(Path(scene).resolve()), "axes": axes, "zip": bool(zip),
                  "overrides": list(overrides)}
    # a directory that holds another sweep's members must not be mixed into this one
    for m, sc in valid:
        old = out / "runs" / m.name / "scene.toml"
        if old.is_file() and _physics(Scene.from_toml(old)) != _physics(sc):
            raise SweepError(f"{old}: holds a run of another scene (the sweep's scene, "
                             "overrides or code defaults changed); give a new --out")
    from hybrid.io.atomic import atomic_write_text

    out.mkdir(parents=True, exist_ok=True)
    atomic_write_text(out / "sweep.json", json.dumps(definition, indent=1) + "\n")
    rows = {}
    for m, err in invalid:
        rows[m.name] = _row(m, "invalid", err, {})
    for m, sc in valid:
        run_dir = out / "runs" / m.name
        run_dir.mkdir(parents=True, exist_ok=True)
        if not (run_dir / "scene.toml").is_file() or member_state(run_dir, sc) != "ok":
            sc.write(run_dir / "scene.toml")
    order = [m.name for m, _ in valid] + [m.name for m, _ in invalid]
    todo = []
    for m, sc in valid:
        run_dir = out / "runs" / m.name
        if member_state(run_dir, sc) == "ok":
            rows[m.name] = _row(m, "ok", "", member_metrics(run_dir))
        else:
            rows[m.name] = _row(m, "incomplete", "not run yet", member_metrics(run_dir))
            todo.append((m, sc))
    results = out / "results.csv"
    _write_results(results, keys, [rows[n] for n in order])
    say = progress or (lambda s: None)
    for line in notices:
        say(f"note: {line}")
    n_done = len(valid) - len(todo)
    if invalid:
        say(f"sweep: {len(invalid)} invalid members recorded, not run")
    say(f"sweep: {len(valid)} members, {n_done} finished before, {len(todo)} to run "
        f"({executor}) in {out}")
    if not todo:
        return [rows[n] for n in order]
    cores = available_cores()
    n_workers = int(workers) if workers else min(len(todo), cores)
    threads = max(1, cores // n_workers)
    if warm:
        from hybrid.warm import warm_scenes

        warm_scenes(sc for _, sc in todo)
    pool = _Dask(n_workers, threads, scheduler) if executor == "dask" else \
        _Processes(n_workers, threads)
    t0 = time.perf_counter()
    failed = finished = 0
    walls = []
    try:
        futures = {pool.submit(str(out / "runs" / m.name)): m for m, _ in todo}
        for fut in pool.as_completed(list(futures)):
            m = futures[fut]
            try:
                status, err = fut.result()
            except Exception as exc:       # the worker itself died
                status, err = "failed", f"{type(exc).__name__}: {exc}"
            metrics = member_metrics(out / "runs" / m.name)
            rows[m.name] = _row(m, status, err, metrics)
            _write_results(results, keys, [rows[n] for n in order])
            finished += 1
            failed += status != "ok"
            walls.append(metrics["wall_s"] if math.isfinite(metrics["wall_s"]) else
                         time.perf_counter() - t0)
            left = len(todo) - finished
            eta = np.mean(walls) * math.ceil(left / n_workers) if left else 0.0
            say(f"[{finished}/{len(todo)}] {m.name}: {status}"
                + (f" ({err})" if err else "")
                + f"; {min(left, n_workers)} running, {failed} failed"
                + (f", ~{format_duration(eta)} left" if left else
                   f"; all done in {format_duration(time.perf_counter() - t0)}"))
    except KeyboardInterrupt:
        pool.close(cancel=True)
        for m, _ in todo:
            if rows[m.name]["status"] == "incomplete":
                rows[m.name] = _row(m, "incomplete", "interrupted",
                                    member_metrics(out / "runs" / m.name))
        _write_results(results, keys, [rows[n] for n in order])
        say(f"sweep: interrupted; rerun the same command to resume ({results})")
        raise
    pool.close()
    return [rows[n] for n in order]


def _physics(scene) -> dict:
    """The resolved scene without the keys a resumed run may change."""
    from hybrid.scene import RESUME_KEYS

    d = scene.to_dict()
    for k in RESUME_KEYS:
        sec, key = k.split(".")
        d.get(sec, {}).pop(key, None)
    return d


def _row(m: Member, status: str, error: str, metrics: dict) -> dict:
    row = {"name": m.name, **dict(m.params), "status": status, "error": error}
    row.update({k: float(metrics.get(k, math.nan)) for k in METRICS})
    return row


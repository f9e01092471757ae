"""Command line: ``hybrid run | resume | info | plot``.

``hybrid run SCENE.toml --out DIR [--set section.key=value ...]`` runs a scene into a run
directory. Bad input (an unknown key, a wrong type, a value out of range, an unusable output
directory) exits with status 2 and one line ``error: ...`` on stderr naming the key, before
anything is written. While it runs, a progress line goes to stdout about once a minute
(``--progress SECONDS``; ``--quiet`` for none), and a summary line at the end.
``hybrid resume RUN_DIR [--set run.t_end=...]`` continues a run from its checkpoint, bit for
bit as if it had not stopped (hybrid.driver.Simulation.from_checkpoint); only the keys of
when to stop and what to write may change.
``hybrid plot RUN_DIR [RUN_DIR ...]`` writes the figures of runs (hybrid.analysis.plots,
hybrid.analysis.maps) as PNGs, several runs overlaid.
"""
from __future__ import annotations

import argparse
import sys
import time
import warnings
from pathlib import Path

__all__ = ["main"]


class _Parser(argparse.ArgumentParser):
    def error(self, message):  # one line, exit 2, as for every other bad input
        sys.stderr.write(f"error: {message}\n")
        raise SystemExit(2)


def _parser() -> argparse.ArgumentParser:
    p = _Parser(prog="hybrid", description="Coupled N-body + SPH simulations of stars "
                "meeting black holes.")
    sub = p.add_subparsers(dest="command", required=True, parser_class=_Parser)
    r = sub.add_parser("run", help="run a scene into a run directory")
    r.add_argument("scene", help="scene TOML file")
    r.add_argument("--out", required=True, help="run directory")
    r.add_argument("--set", dest="overrides", action="append", default=[],
                   metavar="SECTION.KEY=VALUE", help="override a scene key (repeatable)")
    r.add_argument("--overwrite", action="store_true",
                   help="replace a run already in --out")
    _progress_options(r)
    c = sub.add_parser("resume", help="continue a run from its checkpoint")
    c.add_argument("run_dir", help="run directory (holding checkpoint.h5)")
    c.add_argument("--set", dest="overrides", action="append", default=[],
                   metavar="SECTION.KEY=VALUE",
                   help="change when the run stops or what it writes (run.t_end, "
                        "run.max_steps, run.dt_floor, output.*_dt); other keys are refused")
    _progress_options(c)
    i = sub.add_parser("info", help="summarise a run directory or a snapshot, or show a "
                       "scene resolved with its stages")
    i.add_argument("scene", metavar="RUN_DIR | SNAPSHOT | SCENE",
                   help="a run directory (how far it got, N, masses, energy error, stages, "
                        "wall time, whether it finished), a snapshot .h5, or a scene TOML")
    i.add_argument("--set", dest="overrides", action="append", default=[],
                   metavar="SECTION.KEY=VALUE")
    w = sub.add_parser("sweep", help="run a scene over a grid of parameters (every member a "
                       "run directory under OUT/runs, one row each in OUT/results.csv)")
    w.add_argument("scene", help="scene TOML file")
    w.add_argument("--grid", action="append", required=True, metavar="SECTION.KEY=VALUES",
                   help="an axis (repeatable): a list v1,v2,..., a range a:b:n (n values, "
                        "ends included) or a:b:nlog (log-spaced)")
    w.add_argument("--out", required=True, help="the sweep's directory (a rerun resumes it)")
    w.add_argument("--zip", action="store_true",
                   help="pair the axes (all of one length) instead of their product")
    w.add_argument("--set", dest="overrides", action="append", default=[],
                   metavar="SECTION.KEY=VALUE", help="override a key of every member")
    w.add_argument("--executor", default="processes", choices=("processes", "dask"),
                   help="local processes (default) or dask.distributed")
    w.add_argument("--workers", type=int, metavar="N",
                   help="members run at once (default: the cores, at most the members)")
    w.add_argument("--scheduler", metavar="ADDRESS",
                   help="with --executor dask: a running cluster's scheduler (e.g. one of "
                        "dask-jobqueue) instead of a local one")
    w.add_argument("--skip-invalid", action="store_true",
                   help="record members whose scene does not validate as invalid and run "
                        "the others (default: refuse the sweep, nothing written)")
    w.add_argument("--quiet", action="store_true", help="no progress lines")
    g = sub.add_parser("plot", help="write the figures of one run, or of several overlaid, "
                       "as PNGs")
    g.add_argument("run_dirs", nargs="+", metavar="RUN_DIR", help="run directories")
    g.add_argument("--what", default=",".join(PLOTS), metavar="NAMES",
                   help=f"comma-separated figures out of {', '.join(PLOTS)} (default all; "
                        "maps: column density of every snapshot)")
    g.add_argument("--labels", nargs="+", metavar="LABEL",
                   help="one name per run for the legends (default: run.name)")
    g.add_argument("--out", help="where the PNGs go (default RUN_DIR/plots for one run; "
                   "required for several)")
    g.add_argument("--movie", action="store_true",
                   help="also an MP4 of the maps, one per run (imageio-ffmpeg)")
    g.add_argument("--width", type=float, metavar="RSUN",
                   help="side of the maps (default: holds the BH's and the remnant's tracks)")
    g.add_argument("--centre", default="origin", metavar="WHERE",
                   help="centre of the maps: origin (centre of mass, default), bh, densest "
                        "(the densest gas particle) or x,y,z in Rsun")
    g.add_argument("--axis", default="z", choices=("x", "y", "z"),
                   help="line of sight of the maps (default z, the orbit's axis)")
    g.add_argument("--resolution", type=int, default=400, metavar="PIXELS",
                   help="pixels per side of the maps (default 400)")
    g.add_argument("--decades", type=float, default=5.0,
                   help="orders of magnitude of column density the maps' colour scale spans "
                        "below its maximum (default 5)")
    g.add_argument("--fps", type=float, default=10.0, help="frames per second of the movie")
    return p


# the figures ``hybrid plot`` writes, in order (hybrid.analysis.plots.TIME_SERIES + maps)
PLOTS = ("energy", "n_fb", "rates", "orbit", "bound", "maps")


def _progress_options(p) -> None:
    """--progress and --quiet, for the commands that run (run, resume)."""
    p.add_argument("--progress", type=float, default=60.0, metavar="SECONDS",
                   help="a progress line (time reached, wall time, the recent cost per "
                        "t_unit and the time left at that rate) at the first diagnostics "
                        "output after every SECONDS of wall time (default 60; 0: every "
                        "output)")
    p.add_argument("--quiet", action="store_true", help="no progress or summary lines")


def _fail(msg: str) -> int:
    sys.stderr.write(f"error: {msg}\n")
    return 2


def main(argv: list[str] | None = None) -> int:
    args = _parser().parse_args(argv)
    from hybrid.scene import Scene, SceneError

    if args.command == "resume":
        return _resume(args)
    if args.command == "plot":
        return _plot(args)
    if args.command == "sweep":
        return _sweep(args)
    if args.command == "info":
        target = Path(args.scene)
        if target.is_dir() or target.suffix in (".h5", ".hdf5"):
            return _summary(target, args.overrides)
    try:
        with warnings.catch_warnings():
            warnings.simplefilter("ignore", UserWarning)   # printed as notes below
            scene = Scene.from_toml(args.scene, args.overrides)
    except SceneError as exc:
        return _fail(str(exc))
    for line in scene.notices:
        sys.stderr.write(f"note: {line}\n")
    if args.command == "info":
        return _info(scene)
    from hybrid.driver import RunDirectoryError, Simulation
    from hybrid.stars.profiles import ProfileError

    try:
        sim = Simulation(scene, args.out, overwrite=args.overwrite)
    except (SceneError, RunDirectoryError) as exc:
        return _fail(str(exc))
    except ProfileError as exc:   # read when the star is built, before anything is written
        return _fail(f"star.profile: {exc}")
    return _run(sim, args, args.out)


def _sweep(args) -> int:
    """``hybrid sweep SCENE --grid ... --out DIR`` (hybrid.sweep): exit 0 when every member
    finished, 1 when one failed or is incomplete, 2 for a sweep that cannot start."""
    from hybrid.sweep import SweepError, sweep

    try:
        rows = sweep(args.scene, args.grid, args.out, zip=args.zip, overrides=args.overrides,
                     executor=args.executor, workers=args.workers, scheduler=args.scheduler,
                     skip_invalid=args.skip_invalid,
                     progress=None if args.quiet else lambda s: print(s, flush=True))
    except SweepError as exc:
        return _fail(str(exc))
    except KeyboardInterrupt:
        return 130
    bad = [r for r in rows if r["status"] != "ok"]
    if not args.quiet:
        print(f"sweep: {len(rows) - len(bad)} of {len(rows)} members ok; "
              f"{Path(args.out) / 'results.csv'}", flush=True)
    return 1 if bad else 0


def _resume(args) -> int:
    """``hybrid resume RUN_DIR``: Simulation.from_checkpoint, then on as ``run``."""
    from hybrid.driver import RunDirectoryError, Simulation
    from hybrid.scene import SceneError

    try:
        sim = Simulation.from_checkpoint(Path(args.run_dir) / "checkpoint.h5",
                                         args.overrides)
    except (SceneError, RunDirectoryError) as exc:
        return _fail(str(exc))
    except (OSError, ValueError, KeyError) as exc:
        return _fail(f"{args.run_dir}: cannot resume from its checkpoint ({exc})")
    if not args.quiet:
        print(f"{sim.scene.run.name}: resuming at t = {sim.t:.6g} (step {sim.state.steps}) "
              f"to run.t_end = {sim.scene.run.t_end:g}", flush=True)
    return _run(sim, args, args.run_dir)


def _run(sim, args, out) -> int:
    """Run ``sim`` to its run.t_end with progress lines and a summary (``run``, ``resume``)."""
    from hybrid.scene import SceneError

    scene = sim.scene
    if args.progress < 0:
        return _fail(f"--progress: got {args.progress:g}; give seconds >= 0")
    t0 = time.perf_counter()
    if not args.quiet:
        sim.add_output_callback(_Progress(scene.run.name, scene.run.t_end, args.progress, t0))
    try:
        sim.run()
    except SceneError as exc:   # found in the set-up's first pass, before anything is written
        return _fail(str(exc))
    except FloatingPointError as exc:
        # a numerical stop (step below run.dt_floor, u < 0): not bad input, so status 1
        sys.stderr.write(f"error: {exc}; state at the stop in "
                         f"{Path(out) / 'snapshots' / 'crash.h5'}\n")
        return 1
    if not args.quiet:
        from hybrid.analysis.diagnostics import conserved_energy

        e = conserved_energy(sim.diagnostics)
        e0, e1 = e[0], e[-1]
        print(f"{scene.run.name}: t = {sim.t:.6g} t_unit in {sim.state.steps} steps, "
              f"{time.perf_counter() - t0:.2f} s wall; relative change of e_tot + e_acc_cum "
              f"- e_fb_cum {(e1 - e0) / abs(e0) if e0 else 0.0:.3e}; output in {out}")
    return 0



class _Progress:
    """Output callback printing a progress line at most every ``every`` seconds of wall
    time. The rate is that of the interval since the last line, not the run's mean: a
    coupled run slows down as gas settles deep in the BH's well (docs/performance.md), so
    the recent rate is the better guess of what is left."""

    def __init__(self, name: str, t_end: float, every: float, wall0: float):
        self.name, self.t_end, self.every = name, t_end, every
        self.wall0 = self.wall = wall0
        self.t = None

    def __call__(self, sim, row) -> None:
        from hybrid.analysis.summary import format_duration

        now = time.perf_counter()
        if self.t is None:  # the first output (t = 0): the clock starts here
            self.t, self.wall = sim.t, now
            return
        if now - self.wall < self.every or sim.t <= self.t:
            return
        rate = (now - self.wall) / (sim.t - self.t)
        print(f"{self.name}: t = {sim.t:.6g} of {self.t_end:g} t_unit, {sim.state.steps} "
              f"steps, {format_duration(now - self.wall0)} wall; {rate:.3g} s per t_unit lately, "
              f"~{format_duration(rate * max(self.t_end - sim.t, 0.0))} left at that rate",
              flush=True)
        self.t, self.wall = sim.t, now


def _summary(target: Path, overrides) -> int:
    """``hybrid info RUN_DIR | SNAPSHOT`` (hybrid.analysis.summary)."""
    from hybrid.analysis.summary import run_summary, snapshot_summary

    if overrides:
        return _fail("--set: applies to a scene file, not to a run directory or a snapshot")
    if not target.exists():
        return _fail(f"{target}: no such file or directory")
    try:
        lines = run_summary(target) if target.is_dir() else snapshot_summary(target)
    except ValueError as exc:
        return _fail(str(exc))
    print("\n".join(lines))
    return 0


def _plot(args) -> int:
    """``hybrid plot RUN_DIR ...``: the time-series figures, then the maps and movies."""
    what = [w.strip() for w in args.what.split(",") if w.strip()]
    unknown = [w for w in what if w not in PLOTS]
    if unknown or not what:
        return _fail(f"--what: got {args.what!r}; choose from {', '.join(PLOTS)}")
    if args.labels is not None and len(args.labels) != len(args.run_dirs):
        return _fail(f"--labels: {len(args.labels)} labels for {len(args.run_dirs)} runs")
    if args.labels is not None and len(set(args.labels)) != len(args.labels):
        return _fail(f"--labels: got {' '.join(args.labels)}; each run needs its own (they "
                     "name its maps' folder)")
    if args.out is None and len(args.run_dirs) > 1:
        return _fail(f"--out: give a directory for the figures of {len(args.run_dirs)} runs")
    if args.resolution < 16:
        return _fail(f"--resolution: got {args.resolution}; give at least 16 pixels")
    if args.width is not None and not args.width > 0:
        return _fail(f"--width: got {args.width:g}; give a side > 0 in Rsun")
    if not args.decades > 0:
        return _fail(f"--decades: got {args.decades:g}; give a number > 0")
    if not args.fps > 0:
        return _fail(f"--fps: got {args.fps:g}; give frames per second > 0")
    centre = args.centre
    if centre not in ("origin", "bh", "densest"):
        try:
            centre = tuple(float(x) for x in centre.split(","))
        except ValueError:
            centre = ()
        if len(centre) != 3:
            return _fail(f"--centre: got {args.centre!r}; give origin, bh, densest or x,y,z")
    try:
        import matplotlib  # noqa: F401  (hybrid.analysis.plots imports it where it draws)

        from hybrid.analysis import plots
        if "maps" in what:
            import yt
        if args.movie:
            import imageio_ffmpeg  # noqa: F401  (fail before any work, not at the movie)
    except ImportError as exc:
        return _fail(f"hybrid plot needs matplotlib, yt and imageio-ffmpeg ({exc.name} is "
                     f"missing): pip install 'hybrid[viz]'")
    try:
        runs = [plots.load_run(d, None if args.labels is None else args.labels[k])
                for k, d in enumerate(args.run_dirs)]
    except ValueError as exc:
        return _fail(str(exc))
    out = Path(args.out) if args.out is not None else runs[0].path / "plots"
    if out.exists() and not out.is_dir():
        return _fail(f"--out: {out} exists and is not a directory")
    for name in what:
        if name == "maps":
            continue
        fig = plots.TIME_SERIES[name](runs)
        if fig is None:
            print(f"{name}: no run has it (no accretion, no BH or no gas); not written")
            continue
        print(plots.save_figure(fig, out / f"{name}.png"), flush=True)
    if "maps" in what:
        yt.set_log_level(40)   # yt's progress lines would bury ours
        try:
            _maps(runs, out, args, centre)
        except ValueError as exc:
            return _fail(str(exc))
    return 0


def _maps(runs, out: Path, args, centre) -> None:
    """Column-density maps of every snapshot of every run, on one colour scale, and movies."""
    from hybrid.analysis import maps

    per_run = []
    for r in runs:
        snaps = sorted((r.path / "snapshots").glob("snap_*.h5"))
        if not snaps:
            print(f"maps: {r.path} has no snapshots; none written for it")
            continue
        width = args.width or maps.default_width(r.diag, snaps[0])
        per_run.append((r, [maps.column_density(s, width=width, resolution=args.resolution,
                                                centre=centre, axis=args.axis,
                                                label=r.label if len(runs) > 1 else "")
                            for s in snaps], snaps))
    if not per_run:
        return
    vmin, vmax = maps.colour_range([m for _, ms, _ in per_run for m in ms], args.decades)
    for r, ms, snaps in per_run:
        folder = out / "maps" / (r.label if len(runs) > 1 else "")
        movie = None
        if args.movie:
            movie = out / ("maps.mp4" if len(runs) == 1 else f"maps-{r.label}.mp4")
        maps.write_maps(ms, [folder / f"{s.stem}.png" for s in snaps], vmin, vmax,
                        movie=movie, fps=args.fps)
        print(f"{folder}: {len(ms)} maps, Sigma {vmin:.3g}..{vmax:.3g} g/cm^2"
              + (f"; {movie}" if movie else ""), flush=True)


def _info(scene) -> int:
    from hybrid.bridge import Bridge
    from hybrid.pipeline import build_stages
    from hybrid.scene import SceneError

    try:
        stages = build_stages(scene)
    except SceneError as exc:
        return _fail(str(exc))
    print(scene.to_toml())
    print("# stages, in step order (level  name: what; references)")
    for s in stages:
        print(f"#   {s.level:5s}  {s.name}: {s.describe()}")
        for ref in s.references():
            print(f"#          {ref}")
    if stages.hydro is not None:
        bridge = Bridge(scene.timestep, stages.hydro, stages.gravity, stages.coupling,
                        stages.limiters)
        print(f"#   step   {bridge.describe()}")
    return 0


if __name__ == "__main__":  # pragma: no cover
    raise SystemExit(main())

"""Command line: ``hybrid run | info``.

``hybrid run SCENE.toml --out DIR [--set section.key=value ...]`` runs a scene into a run
directory. Bad input (an unknown key, a wrong type, a value out of range, an unusable output
directory) exits with status 2 and one line ``error: ...`` on stderr naming the key, before
anything is written. While it runs, a progress line goes to stdout about once a minute
(``--progress SECONDS``; ``--quiet`` for none), and a summary line at the end.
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
    r.add_argument("--progress", type=float, default=60.0, metavar="SECONDS",
                   help="a progress line (time reached, wall time, the recent cost per "
                        "t_unit and the time left at that rate) at the first diagnostics "
                        "output after every SECONDS of wall time (default 60; 0: every "
                        "output)")
    r.add_argument("--quiet", action="store_true", help="no progress or summary lines")
    i = sub.add_parser("info", help="show the resolved scene and its active stages")
    i.add_argument("scene", help="scene TOML file")
    i.add_argument("--set", dest="overrides", action="append", default=[],
                   metavar="SECTION.KEY=VALUE")
    return p


def _fail(msg: str) -> int:
    sys.stderr.write(f"error: {msg}\n")
    return 2


def main(argv: list[str] | None = None) -> int:
    args = _parser().parse_args(argv)
    from hybrid.scene import Scene, SceneError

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

    try:
        sim = Simulation(scene, args.out, overwrite=args.overwrite)
    except (SceneError, RunDirectoryError) as exc:
        return _fail(str(exc))
    if args.progress < 0:
        return _fail(f"--progress: got {args.progress:g}; give seconds >= 0")
    t0 = time.perf_counter()
    if not args.quiet:
        sim.add_output_callback(_Progress(scene.run.name, scene.run.t_end, args.progress, t0))
    try:
        sim.run()
    except FloatingPointError as exc:
        # a numerical stop (step below run.dt_floor, u < 0): not bad input, so status 1
        sys.stderr.write(f"error: {exc}; state at the stop in "
                         f"{Path(args.out) / 'snapshots' / 'crash.h5'}\n")
        return 1
    if not args.quiet:
        d = sim.diagnostics
        e0, e1 = d["e_tot"][0], d["e_tot"][-1]
        print(f"{scene.run.name}: t = {sim.t:.6g} t_unit in {sim.state.steps} steps, "
              f"{time.perf_counter() - t0:.2f} s wall; relative energy change "
              f"{(e1 - e0) / abs(e0) if e0 else 0.0:.3e}; output in {args.out}")
    return 0


def _duration(seconds: float) -> str:
    if seconds < 120:
        return f"{seconds:.0f} s"
    if seconds < 7200:
        return f"{seconds / 60:.1f} min"
    return f"{seconds / 3600:.1f} h"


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
        now = time.perf_counter()
        if self.t is None:  # the first output (t = 0): the clock starts here
            self.t, self.wall = sim.t, now
            return
        if now - self.wall < self.every or sim.t <= self.t:
            return
        rate = (now - self.wall) / (sim.t - self.t)
        print(f"{self.name}: t = {sim.t:.6g} of {self.t_end:g} t_unit, {sim.state.steps} "
              f"steps, {_duration(now - self.wall0)} wall; {rate:.3g} s per t_unit lately, "
              f"~{_duration(rate * max(self.t_end - sim.t, 0.0))} left at that rate",
              flush=True)
        self.t, self.wall = sim.t, now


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

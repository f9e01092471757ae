"""Which code made a run: the package version and, in a git checkout, the commit of
hybrid/ and whether hybrid/ had changes not committed.

Kept in the run's checkpoint (RunState.extra["code"], one entry per segment of a run that
was resumed, with the time it started from), so ``hybrid info RUN_DIR`` and the reports
built on run directories (benchmarks/thesis_reproduction.py) can say which commit each
figure comes from instead of a note written by hand.
"""
from __future__ import annotations

import functools
import subprocess
from pathlib import Path

__all__ = ["code_version", "describe", "record_segment"]

_PACKAGE = Path(__file__).resolve().parent


@functools.lru_cache(maxsize=1)
def code_version() -> dict:
    """{"version", "commit", "dirty"}: commit (short hash) and dirty (hybrid/ differs from
    it) are None outside a git checkout or without git. Read once per process."""
    # the installed distribution's version (importing hybrid's own __version__ here
    # would make the package import itself)
    from importlib.metadata import PackageNotFoundError, version
    try:
        ver = version("hybrid")
    except PackageNotFoundError:
        ver = None
    out = {"version": ver, "commit": None, "dirty": None}

    def git(*args):
        return subprocess.run(["git", "-C", str(_PACKAGE), *args], capture_output=True,
                              text=True, timeout=10)

    try:
        head = git("rev-parse", "--short", "HEAD")
        if head.returncode != 0:
            return out
        status = git("status", "--porcelain", "--", ".")
    except (OSError, subprocess.SubprocessError):
        return out
    out["commit"] = head.stdout.strip() or None
    if status.returncode == 0:
        out["dirty"] = bool(status.stdout.strip())
    return out


def describe(entry: dict) -> str:
    """One entry as text: "0.1.0 at 7b07a42", "+ changes" when hybrid/ was dirty."""
    s = f"{entry.get('version', '?')}"
    if entry.get("commit"):
        s += f" at {entry['commit']}" + (" + changes" if entry.get("dirty") else "")
    return s


def record_segment(extra: dict, t: float) -> None:
    """Append this process's code_version to extra["code"] as the segment starting at t,
    unless the last segment's code is the same (a resume by the same code adds nothing)."""
    here = code_version()
    segs = extra.setdefault("code", [])
    last = segs[-1] if segs else None
    if last is not None and all(last.get(k) == here[k] for k in here):
        return
    segs.append({**here, "from_t": float(t)})

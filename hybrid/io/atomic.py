"""Atomic file writes: write to a temporary file in the target folder, then rename.

A reader (or a crash) never sees a half-written file: ``os.replace`` is atomic on POSIX when
source and target are on the same file system, which a sibling temporary file guarantees.
"""
from __future__ import annotations

from contextlib import contextmanager
import os
from pathlib import Path
import tempfile

__all__ = ["atomic_path", "atomic_write_text"]


def _umask() -> int:
    mask = os.umask(0o022)    # read by setting: there is no other way
    os.umask(mask)
    return mask


@contextmanager
def atomic_path(path: str | os.PathLike):
    """Yield a temporary path next to ``path``; on success flush it to disk (fsync) and
    rename it onto ``path``, so that even a machine that goes down leaves either the old file
    or the whole new one."""
    path = Path(path)
    path.parent.mkdir(parents=True, exist_ok=True)
    fd, tmp = tempfile.mkstemp(prefix=f".{path.name}.", suffix=".tmp", dir=path.parent)
    # mkstemp makes the file private (0600); the result gets the mode any new file would
    os.fchmod(fd, 0o666 & ~_umask())
    os.close(fd)
    try:
        yield Path(tmp)
        with open(tmp, "rb+") as fh:
            os.fsync(fh.fileno())
        os.replace(tmp, path)
    except BaseException:
        try:
            os.unlink(tmp)
        except FileNotFoundError:
            pass
        raise


def atomic_write_text(path: str | os.PathLike, text: str) -> None:
    """Write ``text`` to ``path`` atomically."""
    with atomic_path(path) as tmp:
        tmp.write_text(text)

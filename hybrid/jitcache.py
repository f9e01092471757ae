"""Keep numba's on-disk cache of the package's kernels in step with the package's source.

numba (``cache=True``) keys each function's cached machine code on that function's own
source file alone. A helper inlined from another module (``inline="always"``: the kernels
of hybrid.kernels, the neighbour staging of hybrid.tree.neighbours, ...) is compiled into
its callers, so editing it, or pulling a version that changes it, leaves the callers'
cached code stale, and they would run the old helper without a word (numba's documentation,
"Cache invalidation": changes in other files are not detected).

``clear_stale`` runs when hybrid is imported: it keeps a stamp of every source file of the
package (path, size, modification time) in ``__pycache__/hybrid-source.stamp`` and, when
the stamp differs, deletes the package's numba cache files (*.nbi, *.nbc) before any kernel
is loaded, so each is compiled again from the current source on first use. An unchanged
package costs one stat per file. A package directory that cannot be written (numba then
caches elsewhere, NUMBA_CACHE_DIR or the user's cache) is left alone.
"""
from __future__ import annotations

import hashlib
import os
from pathlib import Path

__all__ = ["clear_stale", "source_stamp", "STAMP_NAME"]

STAMP_NAME = "hybrid-source.stamp"


def source_stamp(package_dir: Path) -> str:
    """A digest of (relative path, size, mtime) of every .py file under package_dir."""
    h = hashlib.sha256()
    for path in sorted(Path(package_dir).rglob("*.py")):
        st = path.stat()
        h.update(f"{path.relative_to(package_dir)}\0{st.st_size}\0{st.st_mtime_ns}\n"
                 .encode())
    return h.hexdigest()


def clear_stale(package_dir: Path) -> int:
    """Delete the numba cache files under package_dir when its source changed since the
    stamp was written (then write the new stamp, atomically). Returns the number of files
    deleted (0 when the stamp matched, or the directory is not writable)."""
    package_dir = Path(package_dir)
    cache = package_dir / "__pycache__"
    stamp_file = cache / STAMP_NAME
    try:
        stamp = source_stamp(package_dir)
        if stamp_file.is_file() and stamp_file.read_text() == stamp:
            return 0
        if not os.access(cache if cache.is_dir() else package_dir, os.W_OK):
            return 0
        removed = 0
        for pattern in ("*.nbi", "*.nbc"):
            for f in package_dir.rglob(f"__pycache__/{pattern}"):
                try:
                    f.unlink()
                    removed += 1
                except FileNotFoundError:  # another process cleared it first
                    pass
        cache.mkdir(exist_ok=True)
        tmp = cache / f"{STAMP_NAME}.{os.getpid()}.tmp"
        tmp.write_text(stamp)
        os.replace(tmp, stamp_file)
        return removed
    except OSError:
        return 0

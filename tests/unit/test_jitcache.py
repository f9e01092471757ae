"""numba's cache is cleared when any source file of the package changes (hybrid.jitcache):
a cached kernel that inlined a helper from another module must not outlive that helper."""
import os

from hybrid.jitcache import STAMP_NAME, clear_stale


def _package(tmp_path):
    pkg = tmp_path / "pkg"
    (pkg / "sub" / "__pycache__").mkdir(parents=True)
    (pkg / "__pycache__").mkdir()
    (pkg / "kernels.py").write_text("def w(s): return 1 - s\n")
    (pkg / "sub" / "density.py").write_text("from pkg.kernels import w\n")
    return pkg


def _cache_files(pkg):
    files = [pkg / "sub" / "__pycache__" / "density._pass-10.py311.nbi",
             pkg / "sub" / "__pycache__" / "density._pass-10.py311.1.nbc",
             pkg / "__pycache__" / "kernels.w-1.py311.nbi"]
    for f in files:
        f.write_bytes(b"cached")
    return files


def test_an_edit_to_another_module_clears_every_cached_kernel(tmp_path):
    pkg = _package(tmp_path)
    files = _cache_files(pkg)
    pyc = pkg / "__pycache__" / "kernels.cpython-311.pyc"
    pyc.write_bytes(b"bytecode")
    assert clear_stale(pkg) == 3  # no stamp yet: whatever is cached may be stale
    assert not any(f.exists() for f in files) and pyc.exists()  # only numba's files
    assert (pkg / "__pycache__" / STAMP_NAME).is_file()

    files = _cache_files(pkg)
    assert clear_stale(pkg) == 0  # unchanged source: the cache stays
    assert all(f.exists() for f in files)

    # the helper changes (a pull, an edit): the callers' cached code goes too
    kernels = pkg / "kernels.py"
    kernels.write_text("def w(s): return max(1 - s, 0)\n")
    st = kernels.stat()
    os.utime(kernels, ns=(st.st_atime_ns, st.st_mtime_ns + 1_000_000))
    assert clear_stale(pkg) == 3
    assert not any(f.exists() for f in files)
    # a new module counts as a change as well
    _cache_files(pkg)
    (pkg / "sub" / "new.py").write_text("")
    assert clear_stale(pkg) == 3


"""Shared fixtures: paths to the shipped scenes and the shared reference data, and a
relaxed-star cache of the test run's own."""
import os
from pathlib import Path

import pytest

ROOT = Path(__file__).resolve().parents[1]
SCENES = ROOT / "data" / "scenes"
# The thesis's TWIN stellar model lives outside the repository (never committed), in
# ../shared/reference beside the project (CI lays a copy of shared/ beside its clone);
# HYBRID_REFERENCE points elsewhere.
REFERENCE = Path(os.environ.get("HYBRID_REFERENCE", ROOT.parent / "shared" / "reference"))
TWIN_PROFILE = REFERENCE / "m_8_t_5.7.last1.muse_s2mm"


# Under pytest-xdist (the README's `-n 2`) each worker process gets its share of the cores
# for numba's threads, set before anything imports numba: two workers with two threads
# each on two cores would take turns at every parallel launch (a launch took ~8 ms instead
# of ~10 us with another job holding the cores, measured 2026-12-17). Results do not depend
# on the thread count (tests/unit/test_threads.py).
if "PYTEST_XDIST_WORKER" in os.environ and "NUMBA_NUM_THREADS" not in os.environ:
    _workers = int(os.environ.get("PYTEST_XDIST_WORKER_COUNT", "1"))
    os.environ["NUMBA_NUM_THREADS"] = str(max(1, (os.cpu_count() or 1) // _workers))


@pytest.hookimpl(tryfirst=True)
def pytest_sessionstart(session):
    """Under xdist (the README's `-n 2`), before the workers start: compile every kernel
    once, in as many processes as there are workers (hybrid.warm.warm_all). Otherwise each
    worker, notebook kernel and CLI subprocess compiled the same kernels on its own first
    call (~2 min of CPU each for the thesis scene's set on a fresh clone, 2026-12-17).
    Nothing a test checks depends on it: a kernel compiled here is the one a test would
    compile. HYBRID_NO_WARM=1 skips it."""
    config = session.config
    workers = getattr(config.option, "numprocesses", None) or 0
    if ("PYTEST_XDIST_WORKER" in os.environ or not isinstance(workers, int) or workers < 1
            or os.environ.get("HYBRID_NO_WARM")):
        return
    from hybrid.warm import warm_all

    reporter = config.pluginmanager.get_plugin("terminalreporter")
    try:
        wall = warm_all(processes=workers)
        line = (f"hybrid: numba kernels compiled or loaded in {wall:.0f} s ({workers} "
                "processes, hybrid.warm)")
    except Exception as exc:      # only a head start: the tests compile what they need
        line = f"hybrid: warm-up failed ({type(exc).__name__}: {exc}); tests compile as they go"
    if reporter is not None:
        reporter.write_line(line)


def _under_ci() -> bool:
    return os.environ.get("CI", "").lower() in ("1", "true", "yes")


@pytest.fixture(scope="session", autouse=True)
def session_star_cache(tmp_path_factory):
    """Relaxed stars of this pytest run only: each distinct star is relaxed once per run of
    the suite (at most once per worker under xdist), so a change to the relaxation or the hydro is tested on stars it made, never
    answered from a warm ~/.cache/hybrid. Subprocesses of the tests inherit it."""
    old = os.environ.get("HYBRID_CACHE")
    if "PYTEST_XDIST_WORKER" in os.environ:
        # one cache for the run's workers (each worker's base is a folder of the run's):
        # a star is written atomically under a unique temporary name, so two workers that
        # relax the same star at once both leave a whole file
        path = tmp_path_factory.getbasetemp().parent / "hybrid-cache"
        path.mkdir(exist_ok=True)
    else:
        path = tmp_path_factory.mktemp("hybrid-cache")
    os.environ["HYBRID_CACHE"] = str(path)
    yield path
    if old is None:
        os.environ.pop("HYBRID_CACHE", None)
    else:
        os.environ["HYBRID_CACHE"] = old


@pytest.fixture
def scenes_dir() -> Path:
    return SCENES


@pytest.fixture
def twin_profile() -> Path:
    if not TWIN_PROFILE.is_file():
        msg = (f"TWIN reference profile not found at {TWIN_PROFILE} (../shared/reference "
               "beside the project, or HYBRID_REFERENCE)")
        if _under_ci():
            pytest.fail(msg + ": under CI the thesis's star must be tested, not skipped")
        pytest.skip(msg)
    return TWIN_PROFILE

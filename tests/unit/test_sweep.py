"""hybrid.sweep and `hybrid sweep`: grids, the results table, both executors, failures,
reruns and a killed sweep."""
import os
import signal
import subprocess
import sys
import time
from pathlib import Path

import numpy as np
import pytest

import hybrid
from hybrid.orbit import TwoBodyOrbit
from hybrid.sweep import (METRICS, SweepError, grid_members, member_metrics, parse_axis,
                          read_results, sweep)

SCENES = Path(__file__).resolve().parents[2] / "data" / "scenes"
ORBIT = SCENES / "orbit.toml"
THESIS = SCENES / "thesis.toml"
# orbit-only: t = 0..10 at diagnostics every 0.01 (the first periastron is at t = 2.7..6.7)
ORBIT_SETS = ["run.t_end=10", "output.diagnostics_dt=0.01", "output.snapshot_dt=1000",
              "output.checkpoint_dt=1000"]
# coupled, tiny: an unrelaxed 300-particle star that the BH enters within the run
COUPLED_SETS = ["star.n_particles=300", "star.relax=false", "orbit.separation=2.5",
                "run.t_end=0.2", "output.diagnostics_dt=0.05", "output.snapshot_dt=1000",
                "output.checkpoint_dt=0.1"]


def _same(rows_a, rows_b):
    """Rows equal in everything but the wall time."""
    assert [r["name"] for r in rows_a] == [r["name"] for r in rows_b]
    for a, b in zip(rows_a, rows_b):
        for k in a:
            if k == "wall_s":
                continue
            x, y = a[k], b[k]
            if isinstance(x, float) and np.isnan(x):
                assert np.isnan(y), (a["name"], k)
            else:
                assert x == y, (a["name"], k, x, y)


def test_axes_lists_ranges_and_zip():
    assert parse_axis("orbit.periastron=2,3,3.9") == ("orbit.periastron", ["2", "3", "3.9"])
    assert parse_axis("bh.mass=5:50:4") == ("bh.mass", ["5", "20", "35", "50"])
    assert parse_axis("bh.mass=1:100:3log") == ("bh.mass", ["1", "10", "100"])
    assert parse_axis("accretion.model=PK,S,T")[1] == ["PK", "S", "T"]
    axes = [parse_axis("orbit.periastron=2,3"), parse_axis("bh.mass=10,20")]
    product = grid_members(axes)
    assert [m.overrides for m in product][1] == ["orbit.periastron=2", "bh.mass=20"]
    assert len(product) == 4 and len({m.name for m in product}) == 4
    paired = grid_members(axes, zip_axes=True)
    assert [m.overrides for m in paired] == [["orbit.periastron=2", "bh.mass=10"],
                                             ["orbit.periastron=3", "bh.mass=20"]]
    # a directory name is the member's own, whatever the rest of the grid
    assert product[0].name == grid_members([parse_axis("orbit.periastron=2"),
                                            parse_axis("bh.mass=10")])[0].name
    for bad in ("orbit.periastron", "periastron=2,3", "bh.mass=5:1:0", "bh.mass=-1:10:3log",
                "bh.mass=1,,2", "bh.mass=1,1", "bh.mass=a:b:3"):
        with pytest.raises(SweepError):
            parse_axis(bad)
    with pytest.raises(SweepError, match="one length"):
        grid_members([parse_axis("orbit.periastron=2,3"), parse_axis("bh.mass=10")], True)


def test_invalid_members_are_reported_before_anything_is_written(tmp_path):
    out = tmp_path / "sweep"
    # a start separation inside the periastron is no orbit
    with pytest.raises(SweepError, match=r"orbit.periastron_12.*orbit.separation"):
        sweep(ORBIT, {"orbit.periastron": [2, 12]}, out, overrides=ORBIT_SETS)
    with pytest.raises(SweepError, match="orbit.periastrn"):
        sweep(ORBIT, {"orbit.periastrn": [2, 3]}, out, overrides=ORBIT_SETS)
    assert not out.exists()
    r = subprocess.run([sys.executable, "-m", "hybrid.cli", "sweep", str(ORBIT), "--grid",
                        "orbit.periastron=2,12", "--out", str(out)], capture_output=True,
                       text=True)
    assert r.returncode == 2 and r.stderr.startswith("error: ") and \
        len(r.stderr.strip().splitlines()) == 1, r.stderr
    assert not out.exists()
    rows = sweep(ORBIT, {"orbit.periastron": [2, 12]}, out, overrides=ORBIT_SETS,
                 skip_invalid=True, progress=None)
    assert [r["status"] for r in rows] == ["ok", "invalid"]
    assert "orbit.separation" in rows[1]["error"]


def test_orbit_sweep_on_dask_matches_each_member_alone(tmp_path):
    """3 x 3 orbit-only members through a Dask LocalCluster: the rows are those of each
    member run on its own, and the first periastron is Kepler's (time to periastron from
    r0 = 10 Rsun, eccentric anomaly; measured to 1.2e-7 at diagnostics every 0.01)."""
    grid = {"orbit.periastron": [2, 3, 3.9], "bh.mass": "5:50:3log"}
    rows = sweep(ORBIT, grid, tmp_path / "sweep", overrides=ORBIT_SETS, executor="dask",
                 workers=2, progress=None)
    assert len(rows) == 9 and all(r["status"] == "ok" for r in rows)
    assert read_results(tmp_path / "sweep" / "results.csv")[4]["t_peri_first"] == \
        rows[4]["t_peri_first"]
    for r in rows:
        sets = ORBIT_SETS + [f"orbit.periastron={r['orbit.periastron']}",
                             f"bh.mass={r['bh.mass']}"]
        alone = tmp_path / "alone" / r["name"]
        hybrid.run(ORBIT, alone, overrides=sets)
        m = member_metrics(alone)
        assert all(m[k] == r[k] or (np.isnan(m[k]) and np.isnan(r[k]))
                   for k in METRICS if k != "wall_s"), r["name"]
        orbit = TwoBodyOrbit.from_scene(hybrid.Scene.from_toml(ORBIT, sets))
        assert r["t_peri_first"] == pytest.approx(orbit.time_to_periastron, rel=1e-6)
        assert r["sep_min_first"] == pytest.approx(float(r["orbit.periastron"]), rel=1e-7)


@pytest.mark.slow
def test_coupled_sweep_same_on_both_executors(tmp_path):
    grid = {"orbit.periastron": [1, 2], "bh.mass": [10, 15]}
    a = sweep(THESIS, grid, tmp_path / "p", overrides=COUPLED_SETS, workers=2, progress=None)
    b = sweep(THESIS, grid, tmp_path / "d", overrides=COUPLED_SETS, executor="dask",
              workers=2, progress=None)
    assert all(r["status"] == "ok" for r in a)
    _same(a, b)
    assert all(r["t_reached"] == pytest.approx(0.2) for r in a)
    assert all(np.isfinite(r["energy_error"]) and r["m_bound_star"] > 0 for r in a)


def test_failed_member_is_recorded_and_alone_rerun(tmp_path):
    """One member's step floor (run.dt_floor = 1) is above any step: it fails with its
    one-line error, the other finishes; the rerun runs only the failed member."""
    out = tmp_path / "sweep"
    grid = {"run.dt_floor": ["1e-9", "1"]}
    sets = COUPLED_SETS + ["orbit.periastron=1.0"]
    rows = sweep(THESIS, grid, out, overrides=sets, workers=2, progress=None)
    assert [r["status"] for r in rows] == ["ok", "failed"]
    assert "dt_floor" in rows[1]["error"] and "\n" not in rows[1]["error"]
    ok_diag = out / "runs" / rows[0]["name"] / "diagnostics.csv"
    stamp = ok_diag.stat().st_mtime_ns
    lines = []
    again = sweep(THESIS, grid, out, overrides=sets, workers=2, progress=lines.append)
    assert [r["status"] for r in again] == ["ok", "failed"]
    assert ok_diag.stat().st_mtime_ns == stamp
    assert "1 finished before, 1 to run" in lines[0]
    _same([again[0]], [rows[0]])


def _stop_after_next_finish(cmd, out, sig, n_before):
    """Start the sweep ``cmd``, send ``sig`` to its process group once more than
    ``n_before`` members are ok; (return code, stdout, the rows then ok)."""
    proc = subprocess.Popen(cmd, stdout=subprocess.PIPE, stderr=subprocess.STDOUT, text=True,
                            start_new_session=True)
    deadline = time.time() + 120
    done = []
    while time.time() < deadline and proc.poll() is None:
        if (out / "results.csv").exists():
            done = [r for r in read_results(out / "results.csv") if r["status"] == "ok"]
            if len(done) > n_before:
                break
        time.sleep(0.1)
    os.killpg(proc.pid, sig)
    stdout, _ = proc.communicate(timeout=60)
    return proc.returncode, stdout, done


def test_interrupted_and_killed_sweep_completes_without_redoing_members(tmp_path):
    """`hybrid sweep` stopped by Ctrl-C (SIGINT to its process group, as a terminal sends
    it) once a member has finished: status 130, the unfinished members recorded as
    interrupted; then SIGKILLed (with its workers) after the next one; the third run
    finishes the rest and leaves the finished members' files as they were."""
    out = tmp_path / "sweep"
    cmd = [sys.executable, "-m", "hybrid.cli", "sweep", str(ORBIT), "--grid",
           "orbit.periastron=2:5:4", "--out", str(out), "--workers", "1",
           "--set", "run.t_end=40", "--set", "output.diagnostics_dt=0.01",
           "--set", "output.checkpoint_dt=5", "--set", "output.snapshot_dt=1000"]
    rc, stdout, done = _stop_after_next_finish(cmd, out, signal.SIGINT, 0)
    assert rc == 130 and "interrupted" in stdout, stdout
    rows = read_results(out / "results.csv")
    assert 1 <= len(done) < 4, "the interrupt did not land mid-sweep"
    assert all(r["error"] == "interrupted" for r in rows if r["status"] != "ok")
    rc, _, done = _stop_after_next_finish(cmd, out, signal.SIGKILL, len(done))
    assert rc == -signal.SIGKILL and len(done) < 4, "the kill did not land mid-sweep"
    stamps = {r["name"]: (out / "runs" / r["name"] / "diagnostics.csv").stat().st_mtime_ns
              for r in done}
    r = subprocess.run(cmd, capture_output=True, text=True)
    assert r.returncode == 0, r.stderr
    rows = read_results(out / "results.csv")
    assert len(rows) == 4 and all(x["status"] == "ok" for x in rows)
    for name, stamp in stamps.items():
        assert (out / "runs" / name / "diagnostics.csv").stat().st_mtime_ns == stamp
    assert f"{len(done)} finished before" in r.stdout

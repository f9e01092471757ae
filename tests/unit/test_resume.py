"""Resume is exact: a run to T, and the same run to T/2 resumed from its checkpoint to T,
write the same diagnostics rows and the same final snapshot, bit for bit (Sod; a small
coupled run through periastron with the split active, with feedback on, and with a sink)."""
from pathlib import Path

import h5py
import numpy as np
import pytest

import hybrid
from hybrid.cli import main
from hybrid.io.diagnostics import read_diagnostics

SCENES = Path(__file__).resolve().parents[2] / "data" / "scenes"

SOD = ("sod.toml", ["initial.resolution=24", "output.diagnostics_dt=0.005",
                    "output.snapshot_dt=0.02", "output.checkpoint_dt=0.02"], 0.04)
COUPLED = ("thesis.toml", ["star.n_particles=300", "star.relax=false", "orbit.periastron=1.0",
                           "orbit.separation=2.0", "output.diagnostics_dt=0.02",
                           "output.snapshot_dt=0.1", "output.checkpoint_dt=0.1"], 0.2)
CASES = {
    "sod": SOD,
    "coupled-PK": (COUPLED[0], COUPLED[1] + ["accretion.model=PK", "accretion.alpha_edd=100"],
                   COUPLED[2]),
    "coupled-sink": (COUPLED[0], COUPLED[1] + ["accretion.sink=true", "accretion.r_acc=0.3"],
                     COUPLED[2]),
    # the split's levels of substeps (hybrid.bridge): the levels and the last sums of the
    # density they drift from follow from the checkpoint's split
    "coupled-levels": (COUPLED[0], COUPLED[1] + ["timestep.levels=4"], COUPLED[2]),
}


def _run(out, scene_file, sets, t_end):
    scene = hybrid.Scene.from_toml(SCENES / scene_file, sets + [f"run.t_end={t_end}"])
    return hybrid.Simulation(scene, out).run()


def _snapshot(path):
    with h5py.File(path, "r") as f:
        data = {}
        f.visititems(lambda name, obj: data.__setitem__(name, obj[()])
                     if isinstance(obj, h5py.Dataset) else None)
        attrs = {f"{g}:{k}": v for g in ("Header", "Units", "Parameters")
                 for k, v in f[g].attrs.items()}
    return data, attrs


@pytest.mark.parametrize("case", list(CASES))
def test_resume_is_bit_for_bit(tmp_path, case):
    scene_file, sets, t_end = CASES[case]
    full = _run(tmp_path / "full", scene_file, sets, t_end)
    _run(tmp_path / "half", scene_file, sets, t_end / 2)
    resumed = hybrid.Simulation.from_checkpoint(tmp_path / "half" / "checkpoint.h5",
                                                [f"run.t_end={t_end}"])
    assert resumed.t == pytest.approx(t_end / 2, rel=1e-12)
    # before any step, the resumed run measures what the run measured when it stopped
    last = {k: v[-1] for k, v in
            read_diagnostics(tmp_path / "half" / "diagnostics.csv").items()}
    row = resumed.measure()
    for k, v in last.items():
        assert row[k] == pytest.approx(v, rel=1e-12, abs=1e-300), k
    n_levels = []
    resumed.add_output_callback(lambda sim, row: n_levels.append(sim.bridge.state.n_levels))
    resumed.run()
    assert resumed.t == full.t and resumed.state.steps == full.state.steps
    # the rows, as text: every digit
    a = (tmp_path / "full" / "diagnostics.csv").read_text()
    b = (tmp_path / "half" / "diagnostics.csv").read_text()
    assert a == b
    d = read_diagnostics(tmp_path / "full" / "diagnostics.csv")
    late = d["t"] > t_end / 2
    assert late.sum() >= 4
    if case != "sod":
        assert d["n_fast"][late].max() > 0          # the split is active after the resume
    if case == "coupled-levels":
        assert max(n_levels) > 1                    # the split on more than one level
    if case == "coupled-PK":
        assert d["e_fb_cum"][-1] > d["e_fb_cum"][late][0] > 0.0
    if case == "coupled-sink":
        assert d["n_acc"][-1] > d["n_acc"][~late][-1]   # swallowing goes on after it
    snaps_a = sorted(p.name for p in (tmp_path / "full" / "snapshots").glob("snap_*.h5"))
    snaps_b = sorted(p.name for p in (tmp_path / "half" / "snapshots").glob("snap_*.h5"))
    assert snaps_a == snaps_b
    da, aa = _snapshot(tmp_path / "full" / "snapshots" / snaps_a[-1])
    db, ab = _snapshot(tmp_path / "half" / "snapshots" / snaps_b[-1])
    assert set(da) == set(db) and set(aa) == set(ab)
    for k in da:
        np.testing.assert_array_equal(da[k], db[k], err_msg=k)
    for k in aa:
        np.testing.assert_array_equal(aa[k], ab[k], err_msg=k)
    # and the state itself
    for name, arr in full.gas.arrays().items():
        np.testing.assert_array_equal(getattr(resumed.gas, name), arr, err_msg=name)


def test_resume_drops_what_was_written_after_the_checkpoint(tmp_path):
    """A run killed after its last checkpoint left later rows (one cut short) and a later
    snapshot: resuming removes them and writes them again."""
    scene_file, sets, t_end = SOD
    _run(tmp_path / "full", scene_file, sets, t_end)
    _run(tmp_path / "run", scene_file, sets, t_end / 2)
    run = tmp_path / "run"
    full_rows = (tmp_path / "full" / "diagnostics.csv").read_text().splitlines()
    n_half = len(run.joinpath("diagnostics.csv").read_text().splitlines())
    # what a kill would leave: two more rows, the second cut short, and a later snapshot
    with open(run / "diagnostics.csv", "a") as fh:
        fh.write(full_rows[n_half] + "\n" + full_rows[n_half + 1][:17])
    (run / "snapshots" / "snap_0099.h5").write_bytes(b"partial")
    sim = hybrid.Simulation.from_checkpoint(run, [f"run.t_end={t_end}"]).run()
    assert not (run / "snapshots" / "snap_0099.h5").exists()
    assert (run / "diagnostics.csv").read_text() == (tmp_path / "full" /
                                                     "diagnostics.csv").read_text()
    assert len(sim.diagnostics["t"]) == len(full_rows) - 1


def test_resume_cli(tmp_path, capsys):
    """``hybrid resume``: a physics key is refused (exit 2, one line naming it, nothing
    written); a finished run asks for a later run.t_end; run.t_end continues it."""
    scene_file, sets, t_end = SOD
    out = tmp_path / "run"
    args = ["run", str(SCENES / scene_file), "--out", str(out), "--quiet"]
    for s in sets + [f"run.t_end={t_end / 2}"]:
        args += ["--set", s]
    assert main(args) == 0
    capsys.readouterr()
    assert main(["info", str(out)]) == 0       # a summary of the run directory
    info = capsys.readouterr().out
    assert "(finished)" in info and "wall time" in info and "t = 0.02 of" in info
    assert "stages: sph.hydro" in info and "energy:" in info
    assert f"code: hybrid {hybrid.__version__}" in info and "from t = 0" in info
    before = {p: (p.stat().st_mtime_ns, p.read_bytes()) for p in out.rglob("*") if p.is_file()}
    assert main(["resume", str(out), "--set", "sph.n_neighbours=64"]) == 2
    err = capsys.readouterr().err.strip().splitlines()
    assert len(err) == 1 and err[0].startswith("error:") and "sph.n_neighbours" in err[0]
    assert main(["resume", str(out)]) == 2
    err = capsys.readouterr().err
    assert "run.t_end" in err and "reached" in err
    assert main(["resume", str(tmp_path / "nowhere")]) == 2
    assert "no checkpoint" in capsys.readouterr().err
    after = {p: (p.stat().st_mtime_ns, p.read_bytes()) for p in out.rglob("*") if p.is_file()}
    assert after == before
    assert main(["resume", str(out), "--set", f"run.t_end={t_end}", "--quiet"]) == 0
    d = read_diagnostics(out / "diagnostics.csv")
    assert d["t"][-1] == pytest.approx(t_end)
    assert np.all(np.diff(d["t"]) > 0)
    capsys.readouterr()
    assert main(["info", str(out)]) == 0
    assert "t = 0.04 of run.t_end = 0.04 t_unit (finished)" in capsys.readouterr().out
    snap = sorted((out / "snapshots").glob("snap_*.h5"))[-1]
    assert main(["info", str(snap)]) == 0
    info = capsys.readouterr().out
    assert f"t = {t_end:.6g}" in info and "gas: N = " in info
    assert main(["info", str(out / "diagnostics.csv")]) == 2   # neither run, snapshot nor scene


def test_each_segment_of_a_run_records_its_code():
    """RunState.extra["code"]: one entry per segment whose code differs from the last
    (a resume by the same code adds none), with the time it started from."""
    from hybrid.provenance import code_version, describe, record_segment
    extra = {}
    record_segment(extra, 0.0)
    record_segment(extra, 3.0)
    assert extra["code"] == [{**code_version(), "from_t": 0.0}]
    extra["code"][0]["commit"] = "0000000"        # as if an older commit ran the start
    record_segment(extra, 5.0)
    assert [c["from_t"] for c in extra["code"]] == [0.0, 5.0]
    assert describe(extra["code"][0]).startswith(f"{hybrid.__version__} at 0000000")


def test_a_nan_stops_the_run_with_a_crash_snapshot(tmp_path):
    scene_file, sets, t_end = SOD
    scene = hybrid.Scene.from_toml(SCENES / scene_file, sets + [f"run.t_end={t_end}"])
    sim = hybrid.Simulation(scene, tmp_path / "run")
    sim.step()
    sim.gas.u[7] = np.nan
    with pytest.raises(FloatingPointError, match="non-finite gas"):
        sim.step()
    assert (tmp_path / "run" / "snapshots" / "crash.h5").is_file()


def _opens(path: Path) -> None:
    """Every file a run leaves opens: HDF5 files with h5py, the diagnostics as a table."""
    if path.suffix == ".h5":
        with h5py.File(path, "r") as f:
            assert len(f.keys()) > 0
    elif path.name == "diagnostics.csv":
        read_diagnostics(path)
    elif path.suffix == ".toml":
        hybrid.Scene.from_toml(path)


def test_a_killed_run_resumes_to_the_uninterrupted_result(tmp_path):
    """A run SIGKILLed at random moments (three times), each time resumed with ``hybrid
    resume``: every file it left opens (but the temporary ones of an interrupted write,
    which the resume removes), and the finished run equals an uninterrupted one, bit for
    bit."""
    import signal
    import subprocess
    import sys
    import time

    scene_file, sets, _ = SOD
    t_end = 0.2
    sets = [s for s in sets if not s.startswith("output.checkpoint_dt")] + [
        "output.checkpoint_dt=0.01", f"run.t_end={t_end}"]
    ref = tmp_path / "ref"
    args = [sys.executable, "-m", "hybrid.cli", "run", str(SCENES / scene_file), "--quiet"]
    for s in sets:
        args += ["--set", s]
    subprocess.run(args + ["--out", str(ref)], check=True)
    run = tmp_path / "run"
    rng = np.random.default_rng(2026)
    cmd = args + ["--out", str(run)]
    kills = 0
    # each kill once the run has passed a random time, at a random moment of the step
    # it is in (the rows are polled; a kill can land in a step, a snapshot or a checkpoint)
    for target in np.sort(rng.uniform(0.05, 0.95, 3)) * t_end:
        p = subprocess.Popen(cmd)
        diag = run / "diagnostics.csv"
        while p.poll() is None:
            if diag.is_file():
                d = read_diagnostics(diag)
                if d["t"].size and d["t"][-1] >= target:
                    break
            time.sleep(0.01)
        time.sleep(rng.uniform(0.0, 0.05))
        if p.poll() is not None:      # finished before the kill
            break
        p.send_signal(signal.SIGKILL)
        p.wait()
        kills += 1
        left = [f for f in run.rglob("*") if f.is_file()]
        for f in left:
            if not f.name.endswith(".tmp"):
                _opens(f)
        # killed before its first checkpoint (t = 0, after the set-up): nothing to resume,
        # the run starts again
        cmd = ([sys.executable, "-m", "hybrid.cli", "resume", str(run), "--quiet"]
               if (run / "checkpoint.h5").exists() else
               args + ["--out", str(run), "--overwrite"])
    assert kills == 3
    subprocess.run(cmd, check=True)
    assert not list(run.rglob("*.tmp"))
    assert (run / "diagnostics.csv").read_text() == (ref / "diagnostics.csv").read_text()
    da, _ = _snapshot(sorted((ref / "snapshots").glob("snap_*.h5"))[-1])
    db, _ = _snapshot(sorted((run / "snapshots").glob("snap_*.h5"))[-1])
    for k in da:
        np.testing.assert_array_equal(da[k], db[k], err_msg=k)

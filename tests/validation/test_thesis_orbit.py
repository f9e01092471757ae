"""The thesis orbit (q = 3.9, a = 20, r0 = 10; 15 + 8 Msun) run through the CLI, orbit only."""
import subprocess
import sys

import numpy as np
import pytest

from hybrid.io.diagnostics import read_diagnostics
from hybrid.io.snapshot import read_snapshot


def _run(scenes_dir, out, *sets):
    cmd = [sys.executable, "-m", "hybrid.cli", "run", str(scenes_dir / "orbit.toml"),
           "--out", str(out), "--quiet"]
    for s in sets:
        cmd += ["--set", s]
    res = subprocess.run(cmd, capture_output=True, text=True, timeout=600)
    assert res.returncode == 0, res.stderr
    return read_diagnostics(out / "diagnostics.csv")


def _minima(t, s):
    """Times and values of local minima, refined by a parabola through three samples."""
    i = np.where((s[1:-1] < s[:-2]) & (s[1:-1] <= s[2:]))[0] + 1
    out = []
    for k in i:
        y0, y1, y2 = s[k - 1], s[k], s[k + 1]
        h = t[k + 1] - t[k]
        denom = y0 - 2 * y1 + y2
        dx = 0.5 * (y0 - y2) / denom
        out.append((t[k] + dx * h, y1 - 0.25 * (y0 - y2) * dx))
    return np.array(out)


def test_first_periastron(tmp_path, scenes_dir):
    d = _run(scenes_dir, tmp_path / "run", "output.diagnostics_dt=0.001", "run.t_end=10")
    k = np.argmin(d["sep_core"])
    assert d["t"][k] == pytest.approx(5.0306, abs=1e-3), "time of first periastron"
    assert d["sep_core"][k] == pytest.approx(3.900, abs=1e-4), "minimum separation"


def test_period_and_energy_over_t_end(tmp_path, scenes_dir):
    out = tmp_path / "run"
    d = _run(scenes_dir, out)
    assert d["t"][-1] == pytest.approx(1000.0, rel=1e-14)
    rel_err = np.max(np.abs(d["e_tot"] - d["e_tot"][0])) / abs(d["e_tot"][0])
    assert rel_err < 1e-12, f"relative energy error {rel_err:.3e}"
    # periastron passages from the 0.1-spaced diagnostics, refined by parabolas
    m = _minima(d["t"], d["sep_core"])
    assert len(m) == 9  # t = 5.03 + k * 117.18 < 1000
    period = np.diff(m[:, 0])
    assert np.allclose(period, 117.182, atol=2e-3), f"periods {period}"
    # momentum stays zero in the centre-of-mass frame
    assert np.max(np.abs([d["px"], d["py"], d["pz"]])) < 1e-12
    # one snapshot at t = 0, one per snapshot_dt = 10 and the end (which is t = 1000)
    snaps = sorted((out / "snapshots").glob("snap_*.h5"))
    assert len(snaps) == 101
    last = read_snapshot(snaps[-1])
    assert last["time"] == pytest.approx(1000.0)
    assert last["bh"]["Masses"][0] == 15.0 and last["points"]["Masses"][0] == 8.0
    assert (out / "checkpoint.h5").exists()
    resolved = (out / "scene.toml").read_text()
    assert "semimajor_axis = 20.0" in resolved and "constants = \"starsmasher\"" in resolved

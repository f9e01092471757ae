"""hybrid.cli: bad input exits 2 with one line naming the key, and writes nothing."""
import subprocess
import sys

import pytest

ORBIT = """
[initial]
kind = "encounter"
[star]
point_mass = true
{star}
[bh]
{bh}
[orbit]
{orbit}
[run]
t_end = 1.0
"""

GOOD = dict(star="", bh="mass = 15.0", orbit="periastron = 3.9\nsemimajor_axis = 20.0")

BROKEN = [
    ("bh.mass", dict(GOOD, bh="mass = 0.0")),
    ("bh.mass", dict(GOOD, bh="mass = -5")),
    ("star.mass", dict(GOOD, star="mass = 0")),
    ("orbit.periastron", dict(GOOD, orbit="periastron = -1.0\nsemimajor_axis = 20.0")),
    ("orbit.separation", dict(GOOD, orbit="periastron = 3.9\nsemimajor_axis = 20.0\n"
                                          "separation = 2.0")),
    ("orbit.separation", dict(GOOD, orbit="periastron = 3.9\nsemimajor_axis = 5.0")),
    ("orbit.semimajor_axis", dict(GOOD, orbit="periastron = 3.9")),
    ("orbit.semimajor_axis", dict(GOOD, orbit="periastron = 3.9\nsemimajor_axis = 1.0")),
    ("star.profile", dict(GOOD, star='profile = "no_such_profile.data"')),
    ("bh.mass", dict(GOOD, bh='mass = "fifteen"')),
    ("bh.spin", dict(GOOD, bh="mass = 15.0\nspin = 0.5")),
    ("star.point_mass", dict(GOOD, star='point_mass = "yes"')),
]


def _run(args, cwd):
    return subprocess.run([sys.executable, "-m", "hybrid.cli", *args], cwd=cwd,
                          capture_output=True, text=True, timeout=120)


def _assert_clean_failure(res, key, out):
    assert res.returncode == 2, res.stderr
    lines = res.stderr.strip().splitlines()
    assert len(lines) == 1, res.stderr
    assert lines[0].startswith("error: ") and key in lines[0]
    assert "Traceback" not in res.stderr
    assert not out.exists()


@pytest.mark.parametrize("key, parts", BROKEN, ids=[f"{k}-{i}" for i, (k, _) in
                                                     enumerate(BROKEN)])
def test_broken_scene_exits_2(tmp_path, key, parts):
    path = tmp_path / "scene.toml"
    # the first line of ORBIT's [star] already sets point_mass; drop it when overridden
    text = ORBIT.format(**parts)
    if "point_mass =" in parts["star"]:
        text = text.replace("point_mass = true\n", "", 1)
    path.write_text(text)
    out = tmp_path / "run"
    _assert_clean_failure(_run(["run", str(path), "--out", str(out)], tmp_path), key, out)


@pytest.mark.parametrize("override, key", [
    ("orbit.periastron=0", "orbit.periastron"),
    ("orbit.periastorn=3", "orbit.periastorn"),
    ("nosuch.key=1", "nosuch.key"),
    ("sph.kernel=gaussian", "sph.kernel"),
    ("run.t_end=abc", "run.t_end"),
    ("bh.mass", "bh.mass"),
])
def test_bad_override_exits_2(tmp_path, scenes_dir, override, key):
    out = tmp_path / "run"
    res = _run(["run", str(scenes_dir / "orbit.toml"), "--out", str(out), "--set", override],
               tmp_path)
    _assert_clean_failure(res, key, out)


@pytest.mark.parametrize("scene, override, key", [
    ("star.toml", "gravity.self_gravity=false", "gravity.self_gravity"),
    ("sedov.toml", "gravity.self_gravity=true", "gravity.self_gravity"),
    ("star.toml", "star.relax_courant=2", "star.relax_courant"),
    ("star.toml", "star.mass=9", "star.mass"),  # a polytrope is fine: checked below
    # the feedback needs a BH and gas to feed it
    ("star.toml", "accretion.model=PK", "accretion.model"),
    ("orbit.toml", "accretion.model=T", "accretion.model"),
    # what a new user tries: each ran forever or raised a traceback before 2026-12-17
    ("thesis.toml", "run.t_end=inf", "run.t_end"),
    ("star.toml", "star.n_particles=1", "star.n_particles"),
    ("star.toml", "star.n_particles=1000000000000", "star.n_particles"),   # memory
    ("star.toml", "star.profile=NOTAPROFILE", "star.profile"),
])
def test_bad_physics_combinations_exit_2(tmp_path, scenes_dir, scene, override, key):
    if key == "star.mass":
        # a tabulated profile fixes the mass: the scene must agree with it
        prof = tmp_path / "p.txt"
        prof.write_text("0 0 1e17 10 0.7 0.28\n1.99e33 6.96e10 1e3 1e-6 0.7 0.28\n")
        override = [override, f"star.profile='{prof}'", "star.radius=1.0", "star.n_particles=200"]
    elif "NOTAPROFILE" in override:
        # a file that exists but is not a profile
        junk = tmp_path / "notes.txt"
        junk.write_text("these are my notes, not a stellar profile\n")
        override = [override.replace("NOTAPROFILE", f"'{junk}'")]
    else:
        override = [override]
    out = tmp_path / "run"
    args = ["run", str(scenes_dir / scene), "--out", str(out)]
    for o in override:
        args += ["--set", o]
    _assert_clean_failure(_run(args, tmp_path), key, out)


def test_missing_and_malformed_scene_files(tmp_path):
    out = tmp_path / "run"
    _assert_clean_failure(_run(["run", "nope.toml", "--out", str(out)], tmp_path), "scene",
                          out)
    bad = tmp_path / "bad.toml"
    bad.write_text("[bh\nmass = 1")
    _assert_clean_failure(_run(["run", str(bad), "--out", str(out)], tmp_path), "scene", out)


def test_existing_run_is_not_overwritten(tmp_path, scenes_dir):
    out = tmp_path / "run"
    args = ["run", str(scenes_dir / "orbit.toml"), "--out", str(out), "--set",
            "run.t_end=0.5", "--quiet"]
    assert _run(args, tmp_path).returncode == 0
    before = (out / "diagnostics.csv").read_bytes()
    res = _run(args + ["--set", "run.t_end=0.7"], tmp_path)
    assert res.returncode == 2 and "--out" in res.stderr
    assert (out / "diagnostics.csv").read_bytes() == before


def test_info_lists_stages(scenes_dir, tmp_path):
    res = _run(["info", str(scenes_dir / "orbit.toml")], tmp_path)
    assert res.returncode == 0
    assert "nbody.ias15" in res.stdout and "Rein & Spiegel 2015" in res.stdout


def test_overwrite_replaces_the_whole_run(tmp_path, scenes_dir):
    out = tmp_path / "run"
    base = ["run", str(scenes_dir / "orbit.toml"), "--out", str(out), "--quiet"]
    assert _run(base + ["--set", "run.t_end=30"], tmp_path).returncode == 0
    assert len(list((out / "snapshots").glob("snap_*.h5"))) == 4  # t = 0, 10, 20, 30
    assert _run(base + ["--set", "run.t_end=5", "--overwrite"], tmp_path).returncode == 0
    assert len(list((out / "snapshots").glob("snap_*.h5"))) == 2  # t = 0 and the end


def test_numerical_stop_is_one_line_with_status_1_and_a_crash_snapshot(scenes_dir, tmp_path):
    out = tmp_path / "run"
    res = _run(["run", str(scenes_dir / "thesis.toml"), "--out", str(out), "--set",
                "star.n_particles=300", "--set", "star.relax=false", "--set",
                "run.dt_floor=1"], tmp_path)
    assert res.returncode == 1
    lines = res.stderr.strip().splitlines()
    assert len(lines) == 1 and lines[0].startswith("error: ") and "dt_floor" in lines[0]
    assert (out / "snapshots" / "crash.h5").is_file()


def test_progress_lines(tmp_path, scenes_dir):
    base = ["run", str(scenes_dir / "orbit.toml"), "--set", "run.t_end=30", "--set",
            "output.diagnostics_dt=1"]
    res = _run(base + ["--out", str(tmp_path / "a"), "--progress", "0"], tmp_path)
    assert res.returncode == 0, res.stderr
    lines = res.stdout.strip().splitlines()
    # a line at every diagnostics output after the first (orbit.toml: every 1 t_unit),
    # then the summary
    progress = [ln for ln in lines if "left at that rate" in ln]
    assert len(progress) == 30 and lines[-1].startswith("thesis-orbit: t = 30 t_unit in")
    assert progress[-1].startswith("thesis-orbit: t = 30 of 30 t_unit") and "~0 s left" in progress[-1]
    res = _run(base + ["--out", str(tmp_path / "b"), "--progress", "0", "--quiet"], tmp_path)
    assert res.returncode == 0 and res.stdout == ""
    res = _run(base + ["--out", str(tmp_path / "c")], tmp_path)  # default: every 60 s
    assert res.returncode == 0 and "left at that rate" not in res.stdout
    out = tmp_path / "d"
    _assert_clean_failure(_run(base + ["--out", str(out), "--progress", "-1"], tmp_path),
                          "--progress", out)

"""Bad input, every key and every input file kind, as a new user would try it: exit 2, one
line ``error: <key>: ...``, nothing written (DESIGN.md's CLI contract).

The key sweep is generated from the scene schema (hybrid.scene.SECTIONS), so a key added
later is swept too: a value of the wrong type, NaN for a number, each side of its range, an
unknown choice. The edge values below it are those a sweep of every key's edge values
through ``hybrid run`` (2026-12-17) found giving a traceback or a wrong message."""
import dataclasses
from pathlib import Path

import pytest

from hybrid.cli import main
from hybrid.scene import SECTIONS, _base_type

SCENES = Path(__file__).resolve().parents[2] / "data" / "scenes"
# cheap if a bad value were wrongly accepted: the run would then end in a second
SMALL = ["star.n_particles=300", "star.relax=false", "run.t_end=0.002", "run.max_steps=5"]


def _bad_values(f: dataclasses.Field) -> list[str]:
    """TOML values that the key's type, range or choices forbid."""
    t, m = _base_type(f), f.metadata
    if t is bool:
        return ["2", '"yes"']
    if t is str:
        return ["3"] + (['"no_such_choice"'] if m.get("choices") else [])
    out = ['"abc"'] + (["1.5"] if t is int else ["nan"])
    if t is float and not m.get("inf_ok"):
        out.append("inf")
    lo, hi = m.get("lo"), m.get("hi")
    if lo is not None:
        out.append(repr(lo) if m.get("lo_open") else repr(lo - max(1, abs(lo))))
    if hi is not None:
        out.append(repr(hi) if m.get("hi_open") else repr(hi + max(1, abs(hi))))
    return out


CASES = [(f"{sec}.{f.name}", v) for sec, cls in SECTIONS.items()
         for f in dataclasses.fields(cls) for v in _bad_values(f)]


def _refused(capsys, args, key, out):
    assert main(args) == 2
    err = [line for line in capsys.readouterr().err.strip().splitlines()
           if not line.startswith("note:")]
    assert len(err) == 1 and err[0].startswith(f"error: {key}"), err
    assert not Path(out).exists(), "bad input wrote its run directory"


def test_the_sweep_covers_every_key():
    keys = {k for k, _ in CASES}
    assert keys == {f"{s}.{f.name}" for s, c in SECTIONS.items() for f in
                    dataclasses.fields(c)}
    assert len(CASES) > 2 * len(keys)


@pytest.mark.parametrize("key, value", CASES, ids=[f"{k}={v}" for k, v in CASES])
def test_every_key_refuses_values_outside_its_type_and_range(tmp_path, capsys, key, value):
    out = tmp_path / "run"
    args = ["run", str(SCENES / "thesis.toml"), "--out", str(out)]
    for s in SMALL + [f"{key}={value}"]:
        args += ["--set", s]
    _refused(capsys, args, key, out)


# edge values inside the schema's ranges that gave tracebacks (2026-12-17), each now a
# one-line refusal naming the key
EDGES = [
    ("orbit.toml", ["orbit.periastron=1e-300"], "orbit.periastron"),   # e rounds to 1
    ("star.toml", ["star.polytrope_n=4.9999"], "star.polytrope_n"),    # no surface
    # a particle's own kernel term exceeds the density the neighbour number asks for
    ("star.toml", ["sph.n_neighbours=16"], "sph.n_neighbours"),
    ("star.toml", ["sph.kernel='cubic_spline'", "sph.n_neighbours=10"], "sph.n_neighbours"),
    # 300 particles with masses ~ rho and 128 neighbours: the set-up's density pass fails
    ("star.toml", ["star.placement='uniform_number'"], "sph.n_neighbours"),
    # every output interval down to 1e-300 ran forever writing
    ("orbit.toml", ["output.snapshot_dt=1e-300"], "output.snapshot_dt"),
    ("orbit.toml", ["output.diagnostics_dt=1e-12"], "output.diagnostics_dt"),
    ("orbit.toml", ["output.checkpoint_dt=1e-300"], "output.checkpoint_dt"),
    # a limit on StarSmasher's compact-object limit, asked for with the 'hybrid' limits
    ("thesis.toml", ["timestep.dynamical_limit=true"], "timestep.dynamical_limit"),
]


@pytest.mark.parametrize("scene, sets, key", EDGES, ids=[s[-1] for _, s, _ in EDGES])
def test_edge_values_inside_the_ranges_are_refused_clearly(tmp_path, capsys, scene, sets,
                                                           key):
    out = tmp_path / "run"
    args = ["run", str(SCENES / scene), "--out", str(out), "--quiet"]
    for s in SMALL + sets:
        args += ["--set", s]
    _refused(capsys, args, key, out)


def test_a_step_that_is_not_a_number_is_a_numerical_stop(tmp_path, capsys):
    """star.mass = 1e-300 underflows the star's pressure: the run stops at its first step
    with one line (status 1, as any numerical stop) and a crash snapshot."""
    out = tmp_path / "run"
    args = ["run", str(SCENES / "star.toml"), "--out", str(out), "--quiet"]
    for s in SMALL + ["star.mass=1e-300"]:
        args += ["--set", s]
    assert main(args) == 1
    err = capsys.readouterr().err.strip().splitlines()
    assert len(err) == 1 and "the step is not a positive number" in err[0], err
    assert (out / "snapshots" / "crash.h5").is_file()


def test_all_the_gas_may_take_the_substeps(tmp_path):
    """timestep.subcycle_fraction = 1 (its upper bound) runs: np.partition was asked for
    the n-th of n limits (2026-12-17)."""
    args = ["run", str(SCENES / "thesis.toml"), "--out", str(tmp_path / "run"), "--quiet"]
    for s in SMALL + ["orbit.periastron=1.0", "orbit.separation=2.0",
                      "timestep.subcycle_fraction=1.0"]:
        args += ["--set", s]
    assert main(args) == 0


# every kind of input file, broken the ways files are
def _files(tmp_path):
    junk = tmp_path / "junk.bin"
    junk.write_bytes(bytes(range(256)) * 4)
    text = tmp_path / "notes.txt"
    text.write_text("these are my notes\n")
    empty = tmp_path / "empty.txt"
    empty.write_text("")
    truncated = tmp_path / "truncated.h5"
    truncated.write_bytes(b"\x89HDF\r\n\x1a\n" + bytes(100))
    folder = tmp_path / "folder"
    folder.mkdir()
    return dict(junk=junk, text=text, empty=empty, truncated=truncated, folder=folder,
                missing=tmp_path / "missing")


@pytest.mark.parametrize("kind", ["junk", "empty", "folder", "missing"])
def test_a_broken_scene_file(tmp_path, capsys, kind):
    path = _files(tmp_path)[kind]
    _refused(capsys, ["run", str(path), "--out", str(tmp_path / "run")], "scene",
             tmp_path / "run")


@pytest.mark.parametrize("kind", ["junk", "text", "empty", "truncated", "folder", "missing"])
def test_a_broken_profile_file(tmp_path, capsys, kind):
    path = _files(tmp_path)[kind]
    args = ["run", str(SCENES / "star.toml"), "--out", str(tmp_path / "run"), "--set",
            f"star.profile='{path}'"]
    for s in SMALL:
        args += ["--set", s]
    _refused(capsys, args, "star.profile", tmp_path / "run")


@pytest.mark.parametrize("kind", ["junk", "truncated", "empty", "missing"])
def test_a_broken_checkpoint(tmp_path, capsys, kind):
    run = tmp_path / "run"
    run.mkdir()
    src = _files(tmp_path)[kind]
    if src.exists():
        (run / "checkpoint.h5").write_bytes(src.read_bytes())
    before = sorted(p.name for p in run.iterdir())
    assert main(["resume", str(run)]) == 2
    err = capsys.readouterr().err.strip().splitlines()
    assert len(err) == 1 and err[0].startswith("error: "), err
    assert sorted(p.name for p in run.iterdir()) == before


@pytest.mark.parametrize("command", ["info", "plot"])
@pytest.mark.parametrize("kind", ["junk", "truncated", "folder", "missing"])
def test_a_broken_snapshot_or_run_directory(tmp_path, capsys, command, kind):
    path = _files(tmp_path)[kind]
    if kind in ("junk", "truncated"):
        path = path.rename(path.with_suffix(".h5"))
    assert main([command, str(path)]) == 2
    err = capsys.readouterr().err.strip().splitlines()
    assert len(err) == 1 and err[0].startswith("error: "), err

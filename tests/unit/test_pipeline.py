"""hybrid.pipeline: a scene's stages, built once; physics a scene does not name is absent,
and "off" is the same, byte for byte, as absent."""
from pathlib import Path

import h5py
import numpy as np
import pytest

import hybrid
from hybrid.pipeline import build_stages
from hybrid.scene import Scene, SceneError, scene_from_dict
from hybrid.stage import LEVELS, Stage

ENCOUNTER = {"star": {"point_mass": True}, "bh": {}, "orbit": {"semimajor_axis": 20.0}}


def test_orbit_only_is_rebound_alone():
    stages = build_stages(scene_from_dict(ENCOUNTER))
    assert stages.names() == ["nbody.ias15"]
    assert stages.hydro is None and stages.slow == () and stages.fast == ()


def test_stage_list_switches_physics_by_name(scenes_dir):
    gas = scene_from_dict({**ENCOUNTER, "star": {"point_mass": False},
                           "gravity": {"self_gravity": False}})
    # self-gravity off: no tree stage at all; no [accretion]: no BH pass
    assert build_stages(gas).names() == ["sph.hydro", "gravity.point_mass", "nbody.ias15"]
    thesis = build_stages(Scene.from_toml(scenes_dir / "thesis.toml"))
    assert thesis.names() == ["sph.hydro", "gravity.tree", "gravity.point_mass",
                              "nbody.ias15"]
    assert [s.name for s in thesis.slow] == ["sph.hydro", "gravity.tree"]
    assert [s.name for s in thesis.fast] == ["gravity.point_mass"]
    assert thesis.gravity.hydro is thesis.hydro  # one neighbour search for both
    direct = build_stages(Scene.from_toml(scenes_dir / "thesis.toml",
                                          ["gravity.method=direct"]))
    assert direct.names()[1] == "gravity.direct"
    # no [bh]: a gas-only star, no coupling and no REBOUND
    star = build_stages(Scene.from_toml(scenes_dir / "star.toml"))
    assert star.names() == ["sph.hydro", "gravity.tree"]
    # a point-mass core brings the coupling and REBOUND back
    core = build_stages(Scene.from_toml(scenes_dir / "star.toml",
                                        ["star.core_mass=1", "star.core_softening=0.5"]))
    assert core.names() == ["sph.hydro", "gravity.tree", "gravity.point_mass", "nbody.ias15"]
    assert core.nbody.kinds == ("core",)
    # the test boxes: hydro alone
    assert build_stages(Scene.from_toml(scenes_dir / "sod.toml")).names() == ["sph.hydro"]


def test_every_stage_follows_the_protocol(scenes_dir):
    stages = build_stages(Scene.from_toml(scenes_dir / "thesis.toml"))
    for s in stages:
        assert isinstance(s, Stage) and s.level in LEVELS and s.name
        assert isinstance(s.describe(), str) and s.describe()
        refs = s.references()
        assert isinstance(refs, tuple) and refs and all(isinstance(r, str) for r in refs)
        assert set(s.arrays()) <= set(s.ARRAYS)


def test_accretion_none_builds_no_stage_and_each_model_builds_one(scenes_dir):
    thesis = Scene.from_toml(scenes_dir / "thesis.toml")
    assert thesis.accretion.model == "none"
    absent = thesis.replace(accretion=None)
    assert build_stages(thesis).names() == build_stages(absent).names()
    assert build_stages(thesis).accretion is None
    for model in ("PK", "S", "S_thesis", "T", "K"):
        stages = build_stages(thesis.with_overrides([f"accretion.model={model}"]))
        assert stages.accretion.name == f"bh.accretion.{model}"
        # slow, after the hydro (it reads the density pass's rho, h, P)
        assert stages.slow[-1] is stages.accretion and stages.slow[0] is stages.hydro
        assert stages.accretion.describe() and len(stages.accretion.references()) == 2


def test_feedback_models_share_one_interface():
    from hybrid.bh.feedback import MODELS

    assert "none" in MODELS
    for name, module in MODELS.items():
        assert module.NAME == name
        assert isinstance(module.REFERENCE, str) and isinstance(module.ACTIVE, bool)
        assert not module.ACTIVE or callable(module.weights)
    assert sorted(MODELS) == sorted(("none", "PK", "S", "S_thesis", "T", "K"))


def _datasets(path: Path) -> dict:
    out = {}
    with h5py.File(path) as f:
        f.visititems(lambda name, obj: out.__setitem__(name, obj[()])
                     if isinstance(obj, h5py.Dataset) else None)
    return out


def _rebound_state(blob) -> np.ndarray:
    from hybrid.nbody import PointMasses

    pm = PointMasses.from_bytes(blob.tobytes())
    return np.concatenate([pm.masses(), pm.positions().ravel(), pm.velocities().ravel(),
                           [pm.t, pm.dt_last, pm.steps_done]])


def test_accretion_none_runs_byte_for_byte_as_no_accretion(scenes_dir, tmp_path):
    """The same coupled run with [accretion] model = "none" and without [accretion]: the
    same diagnostics.csv bytes, and every dataset of every snapshot and of the checkpoint
    equal to the bit (only the scene text they carry differs)."""
    sets = ["star.n_particles=300", "star.relax=false", "run.t_end=0.3",
            "output.diagnostics_dt=0.1", "output.snapshot_dt=0.15", "orbit.periastron=1.0",
            "orbit.separation=2.0"]
    scene = Scene.from_toml(scenes_dir / "thesis.toml", sets)
    runs = {"none": scene, "absent": scene.replace(accretion=None)}
    for name, sc in runs.items():
        hybrid.Simulation(sc, tmp_path / name).run()
    a, b = tmp_path / "none", tmp_path / "absent"
    assert (a / "diagnostics.csv").read_bytes() == (b / "diagnostics.csv").read_bytes()
    snaps = sorted(p.name for p in (a / "snapshots").glob("*.h5"))
    assert snaps == sorted(p.name for p in (b / "snapshots").glob("*.h5"))
    assert len(snaps) == 3
    for rel in [f"snapshots/{s}" for s in snaps] + ["checkpoint.h5"]:
        da, db = _datasets(a / rel), _datasets(b / rel)
        assert set(da) == set(db), rel
        for key in da:
            x, y = np.asarray(da[key]), np.asarray(db[key])
            if key == "point_masses":  # REBOUND's blob also holds its wall-clock time
                x, y = (_rebound_state(v) for v in (x, y))
            assert x.dtype == y.dtype and x.tobytes() == y.tobytes(), (rel, key)
    # the split was exercised (the BH starts inside the star)
    d = hybrid.io.diagnostics.read_diagnostics(a / "diagnostics.csv")
    assert d["n_sub"].max() > 1


def _keys_beyond_thesis(scenes_dir, name):
    """(the scene data/scenes/<name>, the keys where it differs from thesis.toml); every
    one but run.name must be named in the scene file's header."""
    ours = Scene.from_toml(scenes_dir / "thesis.toml").to_dict()
    scene = Scene.from_toml(scenes_dir / name)
    theirs = scene.to_dict()
    differ = {f"{sec}.{k}" for sec in ours for k in ours[sec]
              if ours[sec][k] != theirs[sec][k]}
    header = (scenes_dir / name).read_text().split("[run]")[0]
    for key in differ - {"run.name"}:
        assert key in header, f"{name}: {key} differs from thesis.toml, not in its header"
    return scene, differ


def test_thesis_starsmasher_differs_from_thesis_only_in_its_documented_keys(scenes_dir):
    """data/scenes/thesis_starsmasher.toml is thesis.toml with StarSmasher's choices, each
    named in its header; it builds StarSmasher's stages and runs."""
    ss_scene, differ = _keys_beyond_thesis(scenes_dir, "thesis_starsmasher.toml")
    assert differ == {"run.name", "sph.kernel", "sph.n_neighbours", "sph.viscosity",
                      "sph.h_law", "sph.hfloor", "sph.hceiling",
                      "gravity.point_mass_softening", "bh.softening", "timestep.subcycle",
                      "timestep.sph", "timestep.cn1", "timestep.cn2", "timestep.cn3",
                      "timestep.proximity", "timestep.cn5", "timestep.cn6", "timestep.cn7",
                      "star.profile", "star.profile_fallback", "star.placement"}
    small = ss_scene.with_overrides(["star.n_particles=300", "star.relax=false",
                                     "run.t_end=0.05", "output.diagnostics_dt=0.05"])
    sim = hybrid.Simulation(small).run()
    assert sim.coupling.average and sim.hydro.point_mass_zeta
    assert np.all(np.isfinite(sim.diagnostics["e_tot"]))


def test_thesis_sink_differs_from_thesis_only_in_its_documented_keys(scenes_dir):
    """data/scenes/thesis_sink.toml (the full scene in under two hours) is thesis.toml with a
    sink of 1 Rsun and the cubic spline, each named in its header; it builds the sink."""
    sink_scene, differ = _keys_beyond_thesis(scenes_dir, "thesis_sink.toml")
    assert differ == {"run.name", "accretion.sink", "accretion.r_acc", "sph.kernel",
                      "sph.n_neighbours"}
    small = sink_scene.with_overrides(["star.n_particles=300", "star.relax=false",
                                       "run.t_end=0.05", "output.diagnostics_dt=0.05"])
    sim = hybrid.Simulation(small).run()
    assert sim.stages.sink is not None
    assert np.all(np.isfinite(sim.diagnostics["e_tot"]))


def test_thesis_starsmasher_runs_the_thesis_twin_star(scenes_dir, twin_profile):
    """Its star.profile finds the TWIN model beside the project (no fallback)."""
    scene = Scene.from_toml(scenes_dir / "thesis_starsmasher.toml")
    assert scene.profile_path().resolve() == twin_profile.resolve()
    assert not scene.notices

"""hybrid.scene: typed sections, validation naming the key, overrides, resolved round trip."""
import math
from pathlib import Path

import pytest

from hybrid.scene import Scene, SceneError, scene_from_dict

SCENES = Path(__file__).resolve().parents[2] / "data" / "scenes"

ENCOUNTER = {"star": {"point_mass": True}, "bh": {}, "orbit": {"semimajor_axis": 20.0}}


def test_defaults_follow_the_thesis():
    s = scene_from_dict(ENCOUNTER)
    assert (s.bh.mass, s.star.mass, s.star.radius) == (15.0, 8.0, 3.821)
    assert (s.orbit.periastron, s.orbit.separation) == (3.9, 10.0)
    assert s.sph is None and s.accretion is None  # absent sections: physics off


def test_resolved_round_trip(tmp_path):
    s = scene_from_dict({**ENCOUNTER, "sph": {"hceiling": math.inf}, "eos": {}})
    path = tmp_path / "scene.toml"
    s.write(path)
    back = Scene.from_toml(path)
    assert back.to_dict() == s.to_dict()
    assert back.sph.hceiling == math.inf


def test_overrides_are_typed_and_validated(scenes_dir):
    s = Scene.from_toml(scenes_dir / "orbit.toml", ["orbit.periastron=2", "run.name=abc",
                                                    "bh.mass=30"])
    assert s.orbit.periastron == 2.0 and isinstance(s.orbit.periastron, float)
    assert s.run.name == "abc" and s.bh.mass == 30.0
    s2 = s.with_overrides(["orbit.eccentricity=1.0"])
    assert s2.orbit.eccentricity == 1.0 and s2.orbit.semimajor_axis is None


@pytest.mark.parametrize("data, key", [
    ({**ENCOUNTER, "bh": {"mass": 0.0}}, "bh.mass"),
    ({**ENCOUNTER, "star": {"mass": -1.0}}, "star.mass"),
    ({**ENCOUNTER, "orbit": {"periastron": 0.0, "semimajor_axis": 20.0}}, "orbit.periastron"),
    ({**ENCOUNTER, "orbit": {"semimajor_axis": 20.0, "separation": 1.0}}, "orbit.separation"),
    ({**ENCOUNTER, "orbit": {"semimajor_axis": 5.0}}, "orbit.separation"),
    ({**ENCOUNTER, "orbit": {"semimajor_axis": 2.0}}, "orbit.semimajor_axis"),
    ({**ENCOUNTER, "orbit": {}}, "orbit.semimajor_axis"),
    ({**ENCOUNTER, "orbit": {"semimajor_axis": 20.0, "eccentricity": 0.5}},
     "orbit.semimajor_axis"),
    ({**ENCOUNTER, "bh": {"mass": "heavy"}}, "bh.mass"),
    ({**ENCOUNTER, "bh": {"mas": 1.0}}, "bh.mas"),
    ({**ENCOUNTER, "blackhole": {}}, "blackhole"),
    ({**ENCOUNTER, "star": {"point_mass": 1}}, "star.point_mass"),
    ({**ENCOUNTER, "star": {"profile": "/no/such/profile.data"}}, "star.profile"),
    ({**ENCOUNTER, "sph": {"kernel": "gaussian"}}, "sph.kernel"),
    ({**ENCOUNTER, "sph": {"hfloor": 1.0, "hceiling": 0.5}}, "sph.hfloor"),
    ({**ENCOUNTER, "run": {"t_end": -1.0}}, "run.t_end"),
    ({**ENCOUNTER, "star": {"n_particles": 10.5}}, "star.n_particles"),
    ({"initial": {"kind": "encounter"}}, "star"),
])
def test_bad_input_names_the_key(data, key):
    with pytest.raises(SceneError) as err:
        scene_from_dict(data)
    assert err.value.key == key
    assert str(err.value).startswith(key)
    assert "\n" not in str(err.value)


def test_split_keys_live_in_timestep_with_the_same_defaults_everywhere():
    """The Bridge's split acts on every point mass: its keys are in [timestep], always
    present, with one set of defaults whether or not there is a [bh] (a star with only its
    point-mass core used proximity_factor 1.0 while a scene with a BH used 0.25)."""
    from hybrid.scene import TimestepParams

    with_bh = scene_from_dict(ENCOUNTER)
    core_only = scene_from_dict({"initial": {"kind": "star"}, "gravity": {},
                                 "star": {"core_mass": 1.0, "core_softening": 0.5}})
    assert with_bh.timestep == core_only.timestep == TimestepParams()
    assert with_bh.timestep.proximity_factor == 0.25
    assert "timestep" in core_only.to_dict()
    for key in ("proximity_factor", "subcycle", "subcycle_fraction", "substep_factor"):
        assert not hasattr(with_bh.bh, key)
    # the old spelling is told where the key went
    with pytest.raises(SceneError) as err:
        scene_from_dict({**ENCOUNTER, "bh": {"subcycle": False}})
    assert err.value.key == "bh.subcycle" and "timestep.subcycle" in str(err.value)


def test_initial_kinds_come_from_one_table():
    import hybrid.initial
    from hybrid.scene import INITIAL_KINDS, InitialParams
    from dataclasses import fields

    kind = next(f for f in fields(InitialParams) if f.name == "kind")
    assert kind.metadata["choices"] == tuple(INITIAL_KINDS)
    assert set(hybrid.initial._BUILDERS) == set(INITIAL_KINDS)


def test_profile_fallback_runs_the_polytrope_and_says_so(tmp_path):
    import warnings

    text = (SCENES / "star.toml").read_text()
    path = tmp_path / "s.toml"
    path.write_text(text)
    with pytest.raises(SceneError) as err:
        Scene.from_toml(path, ["star.profile=missing.txt"])
    assert err.value.key == "star.profile"
    with warnings.catch_warnings(record=True) as caught:
        warnings.simplefilter("always")
        s = Scene.from_toml(path, ["star.profile=missing.txt", "star.profile_fallback=polytrope"])
    assert s.star.profile == "polytrope" and s.profile_path() is None
    assert len(s.notices) == 1 and "missing.txt not found" in s.notices[0]
    assert [str(w.message) for w in caught] == list(s.notices)
    # the resolved scene says what runs, and keeps the notice through overrides
    assert 'profile = "polytrope"' in s.to_toml()
    assert s.with_overrides(["star.n_particles=300"]).notices == s.notices


def test_averaged_softening_comes_without_a_split_notice():
    """The averaged softening is second order with the split, its levels of substeps
    included (tests/unit/test_point_mass.py): no scene warns about it."""
    avg = "gravity.point_mass_softening=average"
    for s in (Scene.from_toml(SCENES / "thesis.toml", [avg, "timestep.levels=4"]),
              Scene.from_toml(SCENES / "thesis.toml", [avg]),
              Scene.from_toml(SCENES / "thesis_starsmasher.toml")):
        assert not any("point_mass_softening" in n for n in s.notices)


def test_dynamical_limit_needs_the_starsmasher_proximity_limit():
    """timestep.dynamical_limit acts on StarSmasher's compact-object limit: with the
    'hybrid' proximity limits (which take the point mass's pull alone already) it is
    refused, naming the key, not ignored."""
    with pytest.raises(SceneError) as err:
        Scene.from_toml(SCENES / "thesis.toml", ["timestep.dynamical_limit=true"])
    assert err.value.key == "timestep.dynamical_limit"
    s = Scene.from_toml(SCENES / "thesis_starsmasher.toml", ["timestep.dynamical_limit=true"])
    assert s.timestep.dynamical_limit is True


def test_resolved_scene_keeps_a_profile_path_that_works_from_anywhere(tmp_path):
    prof = tmp_path / "star" / "p.txt"
    prof.parent.mkdir()
    prof.write_text("0 0 1e17 10 0.7 0.28\n1.99e33 6.96e10 1e3 1e-6 0.7 0.28\n")
    (tmp_path / "star" / "s.toml").write_text((SCENES / "star.toml").read_text())
    s = Scene.from_toml(tmp_path / "star" / "s.toml", ["star.profile=p.txt"])
    run = tmp_path / "elsewhere"
    run.mkdir()
    s.write(run / "scene.toml")
    back = Scene.from_toml(run / "scene.toml")
    assert back.profile_path() == prof.resolve()

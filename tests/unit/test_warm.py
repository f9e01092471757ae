"""hybrid.warm: the warm-up's scene variants must stay valid scenes (warm_all passes over a
variant that fails, so a renamed key would silently leave its kernels to each process)."""
from pathlib import Path

import hybrid
from hybrid.bh.feedback import MODELS
from hybrid.warm import SCENES, shipped_variants


def test_every_variant_is_a_valid_scene_and_every_shipped_scene_and_model_is_covered():
    variants = shipped_variants()
    scenes = [hybrid.Scene.from_toml(p, list(o)) for p, o in variants]  # SceneError if not
    files = {Path(p).name for p, _ in variants}
    assert files == {p.name for p in SCENES.glob("*.toml")} - {"orbit.toml"}
    assert {s.accretion.model for s in scenes if s.accretion is not None} == set(MODELS)
    assert any(s.star.relax for s in scenes if s.star is not None)
    assert all(s.star.n_particles <= 300 for s in scenes if s.star is not None)

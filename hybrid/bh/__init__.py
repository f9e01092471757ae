"""The accretion-feedback layer on the black hole (Seitanakis 2019, sec. 2.2-2.4: Bondi-Hoyle
accretion capped at the Eddington rate, eqs. 2.14-2.16, its feedback energy shared among the
gas near the BH, eqs. 2.17-2.21).

One concern per module, the models interchangeable and chosen by name (SWIFT's
``black_holes/<Model>/``, Phantom's ``ptmass.F90``):

* ``feedback/<model>.py``: how the feedback luminosity is shared among the gas, one file per
  ``accretion.model``, each with the same names (``feedback/__init__.py`` lists them);
* the gas state at the BH and the accretion rates, and sinks, are the next modules here.

``accretion.model = "none"`` (and a scene without [accretion]) builds no stage at all: such a
run is the same, byte for byte, as one without the layer (tests/unit/test_pipeline.py).
"""
from __future__ import annotations

from hybrid.bh.feedback import MODELS
from hybrid.scene import SceneError

__all__ = ["build_accretion_stage", "MODELS"]


def build_accretion_stage(scene):
    """The accretion stage of a scene, or None when it has none (no [accretion] section, or
    accretion.model = "none"); a model that is not available yet is refused, naming the
    key (named physics must run or be refused, never be skipped in silence)."""
    acc = scene.accretion
    if acc is None:
        return None
    model = MODELS.get(acc.model)
    if model is None:
        raise SceneError("accretion.model", f"got {acc.model!r}: accretion feedback is not "
                         "available in this version yet; set accretion.model = 'none'")
    if not model.ACTIVE:
        return None
    return model.build(scene)  # pragma: no cover - no active model ships yet

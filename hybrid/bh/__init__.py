"""The accretion-feedback layer on the black hole (Seitanakis 2019, sec. 2.2-2.4: Bondi-Hoyle
accretion capped at the Eddington rate, eqs. 2.14-2.16, its feedback energy shared among the
gas near the BH, eqs. 2.17-2.21).

One concern per module, the models interchangeable and chosen by name (SWIFT's
``black_holes/<Model>/``, Phantom's ``ptmass.F90``):

* ``rates.py``: the gas state at the BH (kernel-weighted density, sound speed, relative
  velocity) and the accretion and feedback rates (eqs. 2.14-2.16);
* ``feedback/<model>.py``: how the feedback luminosity is shared among the gas, one file per
  ``accretion.model``, each with the same names (``feedback/__init__.py`` lists them);
* ``stage.py``: the stage that puts them into the step (du_fb added to du/dt, eq. 2.21) and
  keeps the injected-energy ledger e_fb_cum.

``accretion.model = "none"`` (and a scene without [accretion]) builds no stage at all: such a
run is the same, byte for byte, as one without the layer (tests/unit/test_pipeline.py).
"""
from __future__ import annotations

from hybrid.bh.feedback import MODELS
from hybrid.bh.stage import AccretionFeedback

__all__ = ["build_accretion_stage", "MODELS"]


def build_accretion_stage(scene, units, hydro):
    """The accretion stage of a scene, or None when it has none (no [accretion] section, or
    accretion.model = "none"). ``hydro``: the scene's SPH stage (its kernel weights the gas
    at the BH)."""
    acc = scene.accretion
    if acc is None:
        return None
    model = MODELS[acc.model]
    if not model.ACTIVE:
        return None
    return AccretionFeedback(scene, units, model, hydro.kid)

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
  keeps the injected-energy ledger e_fb_cum;
* ``sink.py``: beyond the thesis, the BH as a sink particle (accretion.sink; Bate, Bonnell &
  Price 1995): swallowed gas leaves the gas arrays, its mass, momentum and angular momentum
  go to the BH, its energy to the ledger e_acc_cum.

``accretion.model = "none"`` without a sink (and a scene without [accretion]) builds no stage
at all: such a run is the same, byte for byte, as one without the layer
(tests/unit/test_pipeline.py).
"""
from __future__ import annotations

from hybrid.bh.feedback import MODELS
from hybrid.bh.sink import Sink
from hybrid.bh.stage import AccretionFeedback

__all__ = ["build_accretion_stages", "MODELS"]


def build_accretion_stages(scene, units, hydro, self_gravity: bool, average: bool):
    """(sink, feedback) of a scene, each None when absent: the sink with accretion.sink =
    true, the feedback with a model other than "none" (no [accretion] section: neither).
    ``hydro``: the scene's SPH stage (its kernel weights the gas at the BH);
    ``self_gravity``, ``average``: how the gas's energy is counted (the sink's ledger)."""
    acc = scene.accretion
    if acc is None:
        return None, None
    sink = Sink(acc, scene.bh, hydro, self_gravity, average) if acc.sink else None
    model = MODELS[acc.model]
    feedback = AccretionFeedback(scene, units, model, hydro.kid, sink) if model.ACTIVE \
        else None
    return sink, feedback

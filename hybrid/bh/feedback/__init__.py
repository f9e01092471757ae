"""Feedback models: how the BH's feedback luminosity Edot_fb = eps_r eps_f Mdot_BH c^2
(Seitanakis 2019, eq. 2.16) is shared among the gas (eqs. 2.17-2.20), one module per
``accretion.model``, all with the same names:

    NAME       the accretion.model value it answers to
    REFERENCE  the paper and equations it implements
    ACTIVE     whether it builds a stage (False: "none", which costs nothing)
    build(scene) -> the stage (hybrid.stage.Stage), for an ACTIVE model

``MODELS`` maps each accretion.model value that is available to its module.
"""
from hybrid.bh.feedback import none

__all__ = ["MODELS"]

MODELS = {none.NAME: none}

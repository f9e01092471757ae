"""Feedback models: how the BH's feedback luminosity Edot_fb = eps_r eps_f Mdot_BH c^2
(Seitanakis 2019, eq. 2.16) is shared among the gas (eqs. 2.17-2.20), one module per
``accretion.model``, all with the same names:

    NAME       the accretion.model value it answers to
    REFERENCE  the paper and equations it implements
    ACTIVE     whether it builds a stage (False: "none", which costs nothing)
    weights(d2, h, mass, settings, kid, w) -> n_fb
               for an ACTIVE model: each particle's unnormalised weight w_i >= 0 (0
               outside the model's set) from its squared distance d2 to the BH, its h and
               mass; returns the number of particles in the set (n_fb). The stage
               (hybrid.bh.stage) heats du_fb,i/dt = Edot_fb w_i / sum_j m_j w_j, so every
               model satisfies sum_i m_i du_fb,i/dt = Edot_fb (eq. 2.20) by construction.

``MODELS`` maps each accretion.model value to its module.
"""
from hybrid.bh.feedback import k, none, pk, s, s_thesis, t

__all__ = ["MODELS"]

MODELS = {m.NAME: m for m in (none, pk, s, s_thesis, t, k)}

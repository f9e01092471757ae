"""The self-gravity stage: adds kernel-softened gas self-gravity to the gas accelerations.

Built once per Simulation from the scene's [gravity] section. ``compute`` reuses the tree that
the density pass built on the same positions (one tree serves SPH and gravity).
"""
from __future__ import annotations

import numpy as np

from hybrid.gravity.direct import direct_gravity
from hybrid.gravity.tree import tree_gravity

__all__ = ["SelfGravity"]


class SelfGravity:
    """Gas self-gravity: ``compute(gas, tree)`` adds to gas.acc and fills gas.pot."""

    def __init__(self, params, kid: int):
        self.p = params
        self.kid = int(kid)

    def compute(self, gas, tree) -> None:
        if self.p.method == "direct" or tree is None:
            acc, pot = direct_gravity(gas.pos, gas.mass, gas.h, self.kid)
        else:
            acc, pot = tree_gravity(tree, gas.pos, gas.mass, gas.h, self.kid,
                                    float(self.p.theta), bool(self.p.quadrupole))
        gas.acc += acc
        gas.pot = pot

    @staticmethod
    def energy(gas) -> float:
        """E_pot = 1/2 sum_i m_i phi_i."""
        return float(0.5 * np.sum(gas.mass * gas.pot))

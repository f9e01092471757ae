"""Gravity: kernel-softened self-gravity of the gas (Barnes-Hut tree, direct summation as the
reference) and, for coupled runs, softened gas <-> point-mass forces."""

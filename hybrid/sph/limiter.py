"""The timestep limiter of Saitoh & Makino (2009, ApJ 697, L99) over the SPH pair lists.

With individual steps a particle whose step is long does not notice a neighbour whose step
is short (a shock, or gas falling into a well, arriving) until its own step ends; Saitoh &
Makino bound every particle's step by f times the shortest of its neighbours' (f = 4: their
levels of the power-of-two hierarchy differ by at most two), which keeps the energy of a
strong blast into gas at rest. The Bridge's levels (hybrid.bridge, timestep.levels > 1)
apply it to the step limits each time they choose the levels.

The pass is serial (it costs less than waking the threads): the result does not depend on
the thread count.
"""
from __future__ import annotations

import numba as nb
import numpy as np

__all__ = ["neighbour_limit"]


@nb.njit(cache=True)
def _neighbour_min(rows, count, x, out):
    # serial: each pair writes to both of its particles (a few ns per pair, ~0.2 ms for
    # N = 2000 at 58 neighbours; no per-thread buffers needed)
    n = count.shape[0]
    out[:] = x
    for i in range(n):
        xi = x[i]
        for q in range(min(count[i], rows.shape[1])):
            j = rows[i, q]
            if x[j] < out[i]:
                out[i] = x[j]
            if xi < out[j]:
                out[j] = xi


def neighbour_limit(lists, dt: np.ndarray, factor: float) -> np.ndarray:
    """factor x the shortest dt over each particle's neighbours (its own included), from the
    density pass's pair lists ``lists`` = (rows, count): each pair is in one row or both,
    and a pair bounds both of its particles (a particle with a large h holds neighbours
    whose own smaller kernels do not reach it)."""
    rows, count = lists
    out = np.empty(dt.shape[0])
    _neighbour_min(rows, count, dt, out)
    return factor * out

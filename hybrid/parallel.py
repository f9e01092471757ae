"""Thread-count-independent parallel sums: fixed work items.

A pass that writes to particles other than its own (a pair summed once adds to both sides)
cannot let threads share its output arrays. Its work is cut into a fixed number of items,
each summing into its own partial arrays, and the partials are added in item order
afterwards (pytreegrav's per-thread buffers, with a fixed count instead of the thread
count): the result is the same to the bit on any number of threads
(tests/unit/test_threads.py).

* ``PASS_ITEMS`` = 8: passes over all particles (the hydro force pass over the pair lists,
  the softening of the tree's near pairs); 8 balances two to eight threads while the
  partial sums (8 x 5 doubles per particle) stay small.
* ``SUBSET_ITEMS`` = 4: passes over the Bridge's fast particles (a few percent of the gas)
  and their near-field self-gravity.
* ``POINT_MASS_CHUNK`` = 512: gas particles per item of the gas <-> point-mass sums (as
  many items as the gas needs; each item's partials are only n_pm x 3 numbers).

Work item t of T over n things takes ``item_range(t, n, T)``; ``add_items`` adds the
partials to the output in item order.
"""
from __future__ import annotations

import numba as nb
import numpy as np

__all__ = ["PASS_ITEMS", "SUBSET_ITEMS", "POINT_MASS_CHUNK", "item_range", "add_items",
           "max_items", "add_item_sums"]

PASS_ITEMS = 8
SUBSET_ITEMS = 4
POINT_MASS_CHUNK = 512


@nb.njit(cache=True, inline="always")
def item_range(t: int, n: int, n_items: int):
    """The slice [lo, hi) of n things that work item t of n_items takes."""
    return t * n // n_items, (t + 1) * n // n_items


@nb.njit(cache=True, parallel=True)
def _add_items(parts, out):
    for i in nb.prange(out.shape[0]):
        s = out[i]
        for t in range(parts.shape[0]):
            s += parts[t, i]
        out[i] = s


@nb.njit(cache=True, parallel=True)
def _max_items(parts, out):
    for i in nb.prange(out.shape[0]):
        v = parts[0, i]
        for t in range(1, parts.shape[0]):
            v = max(v, parts[t, i])
        out[i] = v


def _flat(parts, out):
    if not (out.flags.c_contiguous and parts.flags.c_contiguous) or \
            parts.shape[1:] != out.shape:
        raise ValueError("work-item sums need C-contiguous parts (T, *out.shape) and out")
    return parts.reshape(parts.shape[0], -1), out.reshape(-1)


def add_items(parts: np.ndarray, out: np.ndarray) -> None:
    """out += parts[0] + parts[1] + ..., added in item order, elementwise. parts has shape
    (T, *out.shape); both C-contiguous (out is updated in place)."""
    _add_items(*_flat(parts, out))


def max_items(parts: np.ndarray, out: np.ndarray) -> None:
    """out = the elementwise maximum over the items of parts (T, *out.shape)."""
    _max_items(*_flat(parts, out))


def add_item_sums(parts: np.ndarray, out: np.ndarray) -> None:
    """out = parts[0] + parts[1] + ... in item order (add_items onto zeros)."""
    out[...] = 0.0
    add_items(parts, out)

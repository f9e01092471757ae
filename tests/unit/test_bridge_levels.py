"""The Bridge's levels of substeps (hybrid.bridge): what each level's evaluation is handed."""
import numpy as np

from hybrid.bridge import Bridge, SplitState


class _Recorder:
    """A slow stage that records what each level's ``subset`` call gets."""

    def __init__(self):
        self.calls = []

    def subset(self, gas, points, view, acc, du, update):
        self.calls.append((view.members.tolist(),
                           None if view.update is None else sorted(view.update.tolist()),
                           update))


def _bridge(level, n_levels):
    b = Bridge.__new__(Bridge)   # only the split's bookkeeping is exercised
    rec = _Recorder()
    b.split_stages = (rec,)
    n = len(level)
    b.state = SplitState.empty(n, n_levels)
    b.state.level = np.array(level, np.int8)
    b._set_levels()
    return b, rec


def test_a_substep_sums_the_density_of_its_levels_when_the_first_is_empty():
    """A substep ending levels 1..3 of which level 1 has no particle: the density of every
    particle of levels 1..3 is summed once, by the first level with members (at 7b7c25a it
    rode on level 1 and was lost: the finer levels' pairs then used a stale h, which made
    the averaged softening's split first order; tests/unit/test_point_mass.py)."""
    b, rec = _bridge([0, 2, 2, 3, 0], n_levels=3)
    sp = b.state
    b._evaluate(None, None, 1, sp.acc_lv, sp.du_lv, update=True)
    assert rec.calls == [([1, 2], [1, 2, 3], True), ([3], None, False)]
    assert not sp.acc_lv[0].any() and not sp.du_lv[0].any()   # the empty level's forces


def test_a_substep_ending_finer_levels_only_sums_those():
    b, rec = _bridge([0, 1, 2, 3, 3], n_levels=3)
    sp = b.state
    b._evaluate(None, None, 2, sp.acc_lv, sp.du_lv, update=True)
    assert rec.calls == [([2], [2, 3, 4], True), ([3, 4], None, False)]
    rec.calls.clear()
    b._evaluate(None, None, 1, sp.acc_lv, sp.du_lv, update=False)   # the closing split
    assert [c[1:] for c in rec.calls] == [(None, False)] * 3

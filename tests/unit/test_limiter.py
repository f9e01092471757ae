"""The Saitoh & Makino (2009) timestep limiter over the SPH pair lists (hybrid.sph.limiter)."""
import numpy as np

from hybrid.sph.limiter import neighbour_limit


def test_limit_is_factor_times_the_shortest_neighbour_both_sides_of_each_pair():
    rng = np.random.default_rng(4)
    n, width = 200, 12
    count = rng.integers(0, width + 1, n)
    rows = np.full((n, width), -1, np.int64)
    pairs = set()
    for i in range(n):
        js = rng.choice(np.delete(np.arange(n), i), count[i], replace=False)
        rows[i, :count[i]] = js
        pairs.update((i, int(j)) for j in js)
    dt = rng.uniform(0.01, 1.0, n)
    ref = dt.copy()
    for i, j in pairs:   # a pair in one row bounds both of its particles
        ref[i] = min(ref[i], dt[j])
        ref[j] = min(ref[j], dt[i])
    np.testing.assert_array_equal(neighbour_limit((rows, count), dt, 4.0), 4.0 * ref)

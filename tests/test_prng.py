"""The compiled per-env normals: distribution against scipy's normal, streams reproducible."""

import numpy as np
from scipy import stats

from quad_env.sim.prng import normals


def draw(seed, n=1_000_000):
    state = np.array([np.uint64(seed)])
    out = np.empty(n)
    normals(state, 0, out)
    return out, state


def test_ziggurat_normals_are_standard_normal():
    x, _ = draw(2024)
    # KS against N(0, 1): at n = 10⁶ the 1 % critical distance is 1.63/√n = 0.0016
    assert stats.kstest(x, "norm").statistic < 0.0016
    assert abs(x.mean()) < 4 / 1000 and abs(x.std() - 1) < 4 * 0.7071 / 1000
    # the tail branch (|x| > r = 3.4426) and beyond: P from the normal CDF, within 4 σ
    for edge in (3.442619855899, 4.0):
        p = 2 * stats.norm.sf(edge)
        assert abs((np.abs(x) > edge).mean() - p) < 4 * np.sqrt(p / x.size)


def test_streams_are_reproducible_and_differ_by_seed():
    a, sa = draw(7, 1000)
    b, sb = draw(7, 1000)
    c, _ = draw(8, 1000)
    np.testing.assert_array_equal(a, b)
    assert sa[0] == sb[0]
    assert abs(np.corrcoef(a, c)[0, 1]) < 4 / np.sqrt(1000)

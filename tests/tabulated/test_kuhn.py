"""KuhnGrid interpolation and the Freudenthal pivot, against closed forms and properties."""

import itertools

import numpy as np
from hypothesis import given
from hypothesis import strategies as st

from controllers.tabulated.kuhn import KuhnGrid, interp_2d, pivot, simplex_vertices
from quad_env.infra.jit import njit


@st.composite
def grids(draw, max_dim=4):
    d = draw(st.integers(1, max_dim))
    npts = draw(st.lists(st.integers(2, 5), min_size=d, max_size=d))
    lo = np.array(draw(st.lists(st.floats(-5, 5), min_size=d, max_size=d)))
    width = np.array(draw(st.lists(st.floats(0.5, 4), min_size=d, max_size=d)))
    return lo, lo + width, np.array(npts)


@given(grids(), st.integers(0, 2**32 - 1))
def test_interpolation_reproduces_affine_functions_exactly(grid, seed):
    lo, hi, npts = grid
    rng = np.random.default_rng(seed)
    a = rng.normal(size=(lo.size, 3))
    b = rng.normal(size=3)
    g = KuhnGrid.from_function(lambda x: x @ a + b, lo, hi, npts)
    x = rng.uniform(lo, hi, size=(50, lo.size))
    np.testing.assert_allclose(g(x), x @ a + b, atol=1e-9)


@given(grids(), st.integers(0, 2**32 - 1))
def test_weights_are_a_partition_of_unity_that_rebuilds_the_point(grid, seed):
    lo, hi, npts = grid
    rng = np.random.default_rng(seed)
    g = KuhnGrid(lo, hi, npts, np.zeros((*npts, 1)))
    x = rng.uniform(lo, hi)
    vertices, weights = g.simplex(x)
    assert np.all(weights >= -1e-15)
    assert abs(weights.sum() - 1.0) < 1e-12
    np.testing.assert_allclose(lo + (weights @ vertices) * g.step, x, atol=1e-9)
    steps = np.diff(vertices, axis=0)  # a Kuhn chain: each edge is one unit step
    assert np.all(np.abs(steps).sum(axis=1) == 1) and np.all(steps >= 0)


def test_interpolant_is_continuous_across_simplex_facets():
    rng = np.random.default_rng(0)
    g = KuhnGrid(np.zeros(3), np.ones(3) * 3, [4, 4, 4], rng.normal(size=(4, 4, 4, 2)))
    for _ in range(200):
        x = rng.uniform(0.2, 2.8, size=3)
        i, j = rng.choice(3, 2, replace=False)
        x[j] = np.floor(x[j]) + (x[i] - np.floor(x[i]))  # on the facet f_i = f_j
        off = np.zeros(3)
        off[i] = 1e-9
        np.testing.assert_allclose(g(x + off), g(x - off), atol=1e-7)
        y = x.copy()
        y[i] = np.round(y[i])  # on a cell face
        np.testing.assert_allclose(g(y + off), g(y - off), atol=1e-7)


def test_error_falls_with_second_order_on_a_smooth_function():
    def f(x):
        return (np.sin(2 * x[:, 0]) * np.cos(x[:, 1]) * np.exp(0.5 * x[:, 2]))[:, None]

    x = np.random.default_rng(1).uniform(0, 1, size=(4000, 3))
    sizes, errors = [], []
    for n in (5, 9, 17, 33):
        g = KuhnGrid.from_function(f, np.zeros(3), np.ones(3), [n] * 3)
        sizes.append(1 / (n - 1))
        errors.append(np.abs(g(x) - f(x)).max())
    order = np.polyfit(np.log(sizes), np.log(errors), 1)[0]
    assert order >= 1.8, (order, errors)


def test_queries_outside_the_grid_are_clamped():
    g = KuhnGrid.from_function(lambda x: x**2, [0.0], [2.0], [5])
    np.testing.assert_allclose(g(np.array([[-1.0], [3.0], [np.nan]])), [[0.0], [4.0], [0.0]])


def test_bad_grid_arguments_raise():
    import pytest

    with pytest.raises(ValueError, match="npts >= 2"):
        KuhnGrid([0.0], [1.0], [1], np.zeros((1, 1)))
    with pytest.raises(ValueError, match="values must have shape"):
        KuhnGrid([0.0], [1.0], [3], np.zeros((4, 1)))


@given(st.integers(2, 5), st.integers(0, 2**32 - 1))
def test_pivot_gives_the_neighbour_across_the_facet(d, seed):
    rng = np.random.default_rng(seed)
    base = rng.integers(2, 6, size=d)
    perm = rng.permutation(d)
    j = int(rng.integers(0, d + 1))
    old = np.empty((d + 1, d), dtype=np.int64)
    simplex_vertices(base, perm, old)
    nb, npm = base.copy(), perm.copy()
    pivot(nb, npm, j)
    new = np.empty_like(old)
    simplex_vertices(nb, npm, new)
    old_set = {tuple(v) for v in old}
    new_set = {tuple(v) for v in new}
    shared = old_set & new_set
    assert shared == old_set - {tuple(old[j])}  # the facet opposite vertex j is shared
    (fresh,) = new_set - old_set
    # the new vertex lies beyond that facet: its weight on vertex j is negative
    mat = np.vstack([old.T.astype(float), np.ones(d + 1)])
    weights = np.linalg.solve(mat, np.r_[fresh, 1.0])
    assert weights[j] < 0
    # and pivoting the new vertex away returns the original simplex
    k = [tuple(v) for v in new].index(fresh)
    pivot(nb, npm, k)
    np.testing.assert_array_equal(nb, base)
    np.testing.assert_array_equal(npm, perm)


def test_every_permutation_is_a_simplex_of_the_cell():
    d = 3
    cell = np.zeros(d, dtype=np.int64)
    volume = 0.0
    for perm in itertools.permutations(range(d)):
        v = np.empty((d + 1, d), dtype=np.int64)
        simplex_vertices(cell, np.array(perm), v)
        volume += abs(np.linalg.det((v[1:] - v[0]).astype(float))) / 6
    assert abs(volume - 1.0) < 1e-12  # the d! simplices fill the unit cube


@njit
def _interp_2d_rows(grid, x):  # pragma: no cover - compiled
    out = np.empty(x.shape[0])
    for i in range(x.shape[0]):
        out[i] = interp_2d(grid, x[i, 0], x[i, 1])
    return out


@given(st.integers(0, 2**32 - 1), st.integers(2, 9), st.integers(2, 9))
def test_scalar_2d_interpolation_is_the_general_one(seed, n0, n1):
    """interp_2d (the prediction map's motor and vertical tables) against interp_point,
    inside, on grid lines and ties (f0 = f1), outside the grid (clamped) and at NaN."""
    rng = np.random.default_rng(seed)
    g = KuhnGrid([-1.0, 0.5], [2.0, 3.0], [n0, n1], rng.normal(size=(n0, n1, 1)))
    x = rng.uniform([-2.0, -0.5], [3.0, 4.0], size=(200, 2))
    f = rng.uniform(0, 1, size=(20, 1))  # ties: the same fraction on both axes
    x[:20] = np.array([-1.0, 0.5]) + (rng.integers(0, 1, size=(20, 2)) + f) * g.step
    x[20:30] = np.array([-1.0, 0.5]) + rng.integers(0, 3, size=(10, 2)) * g.step  # nodes
    x[30, 0] = np.nan
    np.testing.assert_array_equal(_interp_2d_rows(g.tables(), x), g(x)[:, 0])

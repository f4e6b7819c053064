"""SimplexSearch on affine maps: the exact minimiser inside the box, lsq_linear on its boundary."""

import numpy as np
import pytest
from hypothesis import given
from hypothesis import strategies as st
from scipy.optimize import lsq_linear

from controllers.tabulated.simplex_search import SimplexSearch, box_least_squares


def affine_problem(seed, inside):
    rng = np.random.default_rng(seed)
    a = rng.normal(size=(4, 4)) + 2 * np.eye(4)
    b = rng.normal(size=4)
    lo, hi = (0.05, 0.95) if inside else (-0.8, 1.8)
    u_star = rng.uniform(lo, hi, size=4)
    if not inside:
        u_star[rng.integers(4)] = rng.choice([-0.5, 1.5])  # at least one bound is active
    return a, b, u_star, rng.uniform(0, 1, size=4)


@given(st.integers(0, 2**32 - 1))
def test_search_returns_the_exact_minimiser_inside_the_box(seed):
    a, b, u_star, start = affine_problem(seed, inside=True)
    u, diag = SimplexSearch(divisions=8, max_iterations=200).solve_affine(
        a, b, start, a @ u_star + b
    )
    assert diag["reachable"] and not diag["capped"]
    np.testing.assert_allclose(u, u_star, atol=1e-9)


@given(st.integers(0, 2**32 - 1))
def test_search_matches_lsq_linear_on_the_boundary(seed):
    a, b, u_star, start = affine_problem(seed, inside=False)
    target = a @ u_star + b
    u, diag = SimplexSearch(divisions=8, max_iterations=200).solve_affine(a, b, start, target)
    ref = lsq_linear(a, target - b, bounds=(0, 1), method="bvls", tol=1e-12).x
    assert not diag["reachable"]
    np.testing.assert_allclose(u, ref, atol=1e-7)
    assert diag["distance"] == pytest.approx(np.linalg.norm(a @ ref + b - target), abs=1e-7)


def test_iteration_cap_bounds_the_walk_and_still_returns_an_admissible_input():
    a, b, u_star, _ = affine_problem(3, inside=True)
    u, diag = SimplexSearch(divisions=16, max_iterations=2).solve_affine(
        a, b, np.zeros(4), a @ u_star + b
    )
    assert diag["capped"] and diag["iterations"] <= 2
    assert np.all((u >= 0) & (u <= 1))


def test_box_least_squares_is_exact():
    rng = np.random.default_rng(5)
    for _ in range(50):
        g = rng.normal(size=(5, 4))
        off = rng.normal(size=5)
        t = rng.normal(size=5) * 3
        u = np.empty(4)
        box_least_squares(g, off, t, u, np.empty((5, 5)), np.empty(5))
        ref = lsq_linear(g, t - off, bounds=(0, 1), method="bvls", tol=1e-13).x
        np.testing.assert_allclose(u, ref, atol=1e-9)


def test_bad_search_settings_raise():
    with pytest.raises(ValueError, match="divisions must be an integer"):
        SimplexSearch(divisions=0)
    with pytest.raises(ValueError, match="max_iterations must be an integer"):
        SimplexSearch(max_iterations=0)

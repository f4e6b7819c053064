"""SimplexSearch on affine maps: the exact minimiser inside the box, lsq_linear on its boundary,
within its map-read budget."""

import numpy as np
import pytest
from hypothesis import given
from hypothesis import strategies as st
from scipy.optimize import lsq_linear, minimize

from controllers.tabulated.simplex_search import (
    SimplexSearch,
    box_least_squares,
    project_on_simplex,
)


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
    u, diag = SimplexSearch(divisions=8).solve_affine(a, b, start, a @ u_star + b)
    assert diag["reachable"] and not diag["capped"]
    np.testing.assert_allclose(u, u_star, atol=1e-9)


@given(st.integers(0, 2**32 - 1))
def test_search_matches_lsq_linear_on_the_boundary(seed):
    a, b, u_star, start = affine_problem(seed, inside=False)
    target = a @ u_star + b
    u, diag = SimplexSearch(divisions=8).solve_affine(a, b, start, target)
    ref = lsq_linear(a, target - b, bounds=(0, 1), method="bvls", tol=1e-12).x
    assert not diag["reachable"]
    np.testing.assert_allclose(u, ref, atol=1e-7)
    assert diag["distance"] == pytest.approx(np.linalg.norm(a @ ref + b - target), abs=1e-7)


@given(st.integers(0, 2**32 - 1), st.integers(5, 40), st.integers(0, 12), st.integers(0, 4))
def test_the_search_never_reads_the_map_more_than_its_budget(seed, budget, walk, jumps):
    a, b, u_star, start = affine_problem(seed, inside=bool(seed % 2))
    search = SimplexSearch(divisions=16, max_evaluations=budget, walk_steps=walk, max_jumps=jumps)
    u, diag = search.solve_affine(a, b, start, a @ u_star + b)
    assert diag["evaluations"] <= max(budget, 5)  # the first simplex's 5 vertices always
    assert np.all((u >= 0) & (u <= 1))


def test_the_budget_caps_the_walk_and_still_returns_an_admissible_input():
    a, b, u_star, _ = affine_problem(3, inside=True)
    u, diag = SimplexSearch(divisions=16, max_evaluations=7, max_jumps=0).solve_affine(
        a, b, np.zeros(4), a @ u_star + b
    )
    assert diag["capped"] and diag["evaluations"] == 7 and not diag["reachable"]
    assert np.all((u >= 0) & (u <= 1))
    # a long way off, one quasi-gradient jump gets there in fewer reads than the walk alone
    walk_only = SimplexSearch(divisions=16, max_evaluations=400, max_jumps=0, walk_steps=400)
    _, walked = walk_only.solve_affine(a, b, np.zeros(4), a @ u_star + b)
    _, jumped = SimplexSearch(divisions=16).solve_affine(a, b, np.zeros(4), a @ u_star + b)
    assert walked["reachable"] and jumped["reachable"]
    assert jumped["evaluations"] < walked["evaluations"]


@given(st.integers(0, 2**32 - 1), st.integers(2, 5))
def test_projection_on_a_simplex_is_the_nearest_point(seed, nv):
    """Against SLSQP on min ||yᵀλ − t|| over λ ≥ 0, Σλ = 1."""
    rng = np.random.default_rng(seed)
    y = rng.normal(size=(nv, 4))
    t = rng.normal(size=4) * 2
    lam = np.empty(nv)
    dist = project_on_simplex(
        y, t, lam, np.empty(nv), np.empty(nv, np.int64), np.empty((4, 4)), np.empty(4)
    )
    ref = minimize(
        lambda w: np.sum((w @ y - t) ** 2),
        np.full(nv, 1.0 / nv),
        jac=lambda w: 2 * y @ (w @ y - t),
        method="SLSQP",
        bounds=[(0, 1)] * nv,
        constraints={"type": "eq", "fun": lambda w: w.sum() - 1},
        options={"ftol": 1e-15, "maxiter": 500},
    )
    assert lam.min() >= 0 and lam.sum() == pytest.approx(1.0)
    assert dist == pytest.approx(np.linalg.norm(lam @ y - t), abs=1e-12)
    assert dist <= np.sqrt(ref.fun) + 1e-7


@given(st.integers(0, 2**32 - 1), st.floats(1e2, 1e6))
def test_the_nearest_point_of_a_simplex_far_from_the_origin_is_the_one_near_it(seed, far):
    """Translation invariance: a simplex with edges of 1e-3 whose outputs lie ``far`` from the
    origin (the map's outputs are rates of up to tens of rad/s, its edges far smaller) has
    the weights it has at the origin. Normal equations read from the Gram matrix of the
    vertices, y yᵀ, cancel |y|² down to the edges' size (the largest change of a weight over
    300 seeds: 6.7e-6 at 1e2, 3.5e-2 at 1e4, no digit at 1e6; from the edges 2.0e-11, 3.0e-9
    and 3.4e-7, over 3,000 seeds at 1e6 3.5e-6)."""
    rng = np.random.default_rng(seed)
    shape = rng.normal(size=(5, 4))
    if np.linalg.cond(shape[1:] - shape[0]) > 50:  # a well-shaped simplex: its weights unique
        shape[1:] = shape[0] + np.eye(4) + 0.1 * rng.normal(size=(4, 4))
    target = rng.normal(size=4) * 3  # mostly outside: the nearest point on a face
    offset = rng.normal(size=4)
    offset *= far / np.linalg.norm(offset)
    scratch = (np.empty(5), np.empty(5, np.int64), np.empty((4, 4)), np.empty(4))
    near, away = np.empty(5), np.empty(5)
    d_near = project_on_simplex(1e-3 * shape, 1e-3 * target, near, *scratch)
    d_away = project_on_simplex(offset + 1e-3 * shape, offset + 1e-3 * target, away, *scratch)
    assert np.abs(away - near).max() <= 1e-5
    assert d_away == pytest.approx(d_near, rel=1e-6, abs=1e-12)


@given(
    st.integers(0, 2**32 - 1),
    st.integers(2, 5),
    st.sampled_from(["general", "repeated vertex", "vertex on an edge", "flat"]),
)
def test_wolfes_method_finds_the_nearest_face_of_the_enumeration(seed, nv, kind):
    """Wolfe's method against every face tried, on simplices of any scale, degenerate ones
    included (a repeated vertex, a vertex on an edge, all vertices in one plane of R^4)."""
    from controllers.tabulated.simplex_search import _nearest_by_faces, _nearest_by_wolfe

    rng = np.random.default_rng(seed)
    y = rng.normal(size=(nv, 4)) * 10.0 ** rng.uniform(-2, 2)
    if kind == "repeated vertex":
        y[-1] = y[0]
    elif kind == "vertex on an edge" and nv > 2:
        y[-1] = 0.3 * y[0] + 0.7 * y[1]
    elif kind == "flat":
        y[:, 2:] = 0.0
    t = rng.normal(size=4) * 10.0 ** rng.uniform(-1, 2)
    scratch = (np.empty(nv), np.empty(nv, np.int64), np.empty((4, 4)), np.empty(4))
    lam, every = np.zeros(nv), np.zeros(nv)
    wolfe = _nearest_by_wolfe(y, t, lam, *scratch)
    faces = _nearest_by_faces(y, t, every, *scratch)
    assert wolfe >= 0.0  # converged (the enumeration is its fallback)
    assert lam.min() >= -1e-10 and lam.sum() == pytest.approx(1.0)
    assert np.sqrt(wolfe) == pytest.approx(np.linalg.norm(lam @ y - t), rel=1e-9, abs=1e-12)
    assert np.sqrt(wolfe) == pytest.approx(np.sqrt(faces), rel=1e-9, abs=1e-9)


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


def gain_of_kind(rng, kind):
    """A 4 × 4 gain of random column scales: full, or singular as the map's can be (a rotor
    with no effect, two rotors with the same, an output no rotor moves)."""
    g = rng.normal(size=(4, 4)) * 10.0 ** rng.uniform(-2, 2, size=4)
    if kind == "zero column":
        g[:, rng.integers(4)] = 0.0
    elif kind == "repeated column":
        g[:, 1] = g[:, 0]
    elif kind == "zero row":  # the vertical table flat where it is read
        g[3] = 0.0
    return g


@given(st.integers(0, 2**32 - 1), st.sampled_from(["full", "zero column", "repeated column"]))
def test_box_least_squares_matches_bvls_on_any_gain(seed, kind):
    """Random scales and targets far outside the reachable set; rank-deficient gains (a rotor
    with no effect, two rotors with the same) restart the active set from a corner."""
    rng = np.random.default_rng(seed)
    g = gain_of_kind(rng, kind)
    off = rng.normal(size=4)
    t = rng.normal(size=4) * 10.0 ** rng.uniform(-1, 2)
    u = np.empty(4)
    value = box_least_squares(g, off, t, u, np.empty((4, 4)), np.empty(4))
    ref = lsq_linear(g, t - off, bounds=(0, 1), method="bvls", tol=1e-13).x
    assert np.all((u >= 0) & (u <= 1))
    best = np.sum((g @ ref + off - t) ** 2)
    assert value == pytest.approx(np.sum((g @ u + off - t) ** 2), rel=1e-9, abs=1e-9)
    assert value <= best * (1 + 1e-9) + 1e-9
    if kind == "full":  # a unique minimiser
        np.testing.assert_allclose(u, ref, atol=1e-7)


@given(st.integers(0, 2**32 - 1), st.sampled_from(["zero column", "repeated column", "zero row"]))
def test_the_active_set_from_a_corner_solves_singular_gains(seed, kind):
    """A singular Gram matrix stops the active set from the centre at once; from the corner
    the centre's gradient points to it converges, to lsq_linear's optimum value, so the 3^d
    enumeration is left to rounding alone."""
    from controllers.tabulated.simplex_search import _box_active_set

    rng = np.random.default_rng(seed)
    g = gain_of_kind(rng, kind)
    off, t = rng.normal(size=4), rng.normal(size=4) * 10.0 ** rng.uniform(-1, 2)
    gram, lin = g.T @ g, g.T @ (off - t)
    scratch = (np.empty((4, 4)), np.empty(4), np.empty(4), np.empty(4))
    x, state = np.full(4, 0.5), np.zeros(4, np.int64)
    assert not _box_active_set(gram, lin, x, state, *scratch)
    centre = lin + gram @ np.full(4, 0.5)
    x, state = np.where(centre < 0, 1.0, 0.0), np.where(centre < 0, 2, 1).astype(np.int64)
    assert _box_active_set(gram, lin, x, state, *scratch)
    ref = lsq_linear(g, t - off, bounds=(0, 1), method="bvls", tol=1e-13).x
    best = np.sum((g @ ref + off - t) ** 2)
    assert np.sum((g @ x + off - t) ** 2) <= best * (1 + 1e-9) + 1e-9
    assert np.all((x >= 0) & (x <= 1))


def test_bad_search_settings_raise():
    with pytest.raises(ValueError, match="divisions must be an integer"):
        SimplexSearch(divisions=0)
    with pytest.raises(ValueError, match="max_evaluations must be an integer"):
        SimplexSearch(max_evaluations=0)
    with pytest.raises(ValueError, match="walk_steps must be an integer"):
        SimplexSearch(walk_steps=-1)
    with pytest.raises(ValueError, match="max_jumps must be an integer"):
        SimplexSearch(max_jumps=1.5)

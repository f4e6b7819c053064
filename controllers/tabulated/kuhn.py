"""KuhnGrid: a regular grid of vector values with barycentric interpolation on Kuhn simplices.

The Kuhn (Freudenthal) triangulation splits each grid cell ``c + [0, 1]^d`` into d! simplices,
one per ordering π of the coordinates: the vertices are ``v_0 = c`` and
``v_j = v_{j−1} + e_{π(j)}``. A point with fractional coordinates f lies in the simplex of the
permutation that sorts f in decreasing order, with barycentric weights
``w_0 = 1 − f_{π(1)}``, ``w_j = f_{π(j)} − f_{π(j+1)}``, ``w_d = f_{π(d)}``: d + 1 table reads
per query (paper section 3.1, "barycentric linear interpolation"). The same simplices, walked
with the Freudenthal pivot rule (:func:`pivot`), are the search space of the simplex search.
"""

from __future__ import annotations

from collections import namedtuple

import numpy as np

from quad_env.infra.jit import njit as _jit
from quad_env.infra.jit import njit_inline as _jit_inline

#: A grid's arrays as the compiled code reads them (:meth:`KuhnGrid.tables`): corner ``lo``
#: (d,), ``step`` (d,), points per axis ``npts`` (d,), C-order ``strides`` (d,) and
#: ``values`` (prod(npts), m).
Grid = namedtuple("Grid", "lo step npts strides values")


@_jit_inline
def locate(x, lo, step, npts, cell, frac, perm):  # pragma: no cover - compiled
    """Cell index, fractional coordinates and sorting permutation of point x (clamped)."""
    d = x.shape[0]
    for i in range(d):
        t = (x[i] - lo[i]) / step[i]
        top = npts[i] - 1
        if not t > 0.0:  # also catches NaN
            t = 0.0
        elif t > top:
            t = float(top)
        c = int(t)
        if c > top - 1:
            c = top - 1
        cell[i] = c
        frac[i] = t - c
        perm[i] = i
    # insertion sort of the axes by decreasing fractional part (d is small)
    for i in range(1, d):
        k = perm[i]
        j = i - 1
        while j >= 0 and frac[perm[j]] < frac[k]:
            perm[j + 1] = perm[j]
            j -= 1
        perm[j + 1] = k


@_jit_inline
def interp_point(x, lo, step, npts, strides, values, out, cell, frac, perm):  # pragma: no cover
    """out[:] = the interpolant at x (its first len(out) outputs); ``cell``, ``frac``,
    ``perm`` are work arrays (d,)."""
    d = x.shape[0]
    m = min(out.shape[0], values.shape[1])
    locate(x, lo, step, npts, cell, frac, perm)
    flat = 0
    for i in range(d):
        flat += cell[i] * strides[i]
    w = 1.0 - frac[perm[0]] if d > 0 else 1.0
    for k in range(m):
        out[k] = w * values[flat, k]
    for j in range(d):
        axis = perm[j]
        flat += strides[axis]
        w = frac[axis] - (frac[perm[j + 1]] if j + 1 < d else 0.0)
        for k in range(m):
            out[k] += w * values[flat, k]


@_jit_inline
def _axis(x, lo, step, n):  # pragma: no cover - compiled
    """Cell and fraction of x on one axis of n points (clamped, as :func:`locate`)."""
    t = (x - lo) / step
    top = n - 1
    if not t > 0.0:  # also catches NaN
        t = 0.0
    elif t > top:
        t = float(top)
    c = min(int(t), top - 1)
    return c, t - c


@_jit_inline
def interp_2d(grid, x0, x1):  # pragma: no cover - compiled
    """:func:`interp_point` of a 2-D grid with one output, on scalars: the same numbers
    without the work arrays (a general call costs far more than these few operations)."""
    c0, f0 = _axis(x0, grid.lo[0], grid.step[0], grid.npts[0])
    c1, f1 = _axis(x1, grid.lo[1], grid.step[1], grid.npts[1])
    s0 = grid.strides[0]
    s1 = grid.strides[1]
    v = grid.values
    flat = c0 * s0 + c1 * s1
    if f0 >= f1:  # the simplex of the permutation sorting f decreasing (ties: axis 0 first)
        return (1.0 - f0) * v[flat, 0] + (f0 - f1) * v[flat + s0, 0] + f1 * v[flat + s0 + s1, 0]
    return (1.0 - f1) * v[flat, 0] + (f1 - f0) * v[flat + s1, 0] + f0 * v[flat + s0 + s1, 0]


@_jit
def interp_batch(grid, points, out):  # pragma: no cover - compiled
    """Interpolant of the :data:`Grid` ``grid`` at every row of ``points`` (n, d) into
    ``out`` (n, m)."""
    lo, step, npts, strides, values = grid.lo, grid.step, grid.npts, grid.strides, grid.values
    d = points.shape[1]
    cell = np.empty(d, dtype=np.int64)
    frac = np.empty(d)
    perm = np.empty(d, dtype=np.int64)
    for i in range(points.shape[0]):
        interp_point(points[i], lo, step, npts, strides, values, out[i], cell, frac, perm)


@_jit
def simplex_weights(grid, x, vertices, weights):  # pragma: no cover - compiled
    """The Kuhn simplex of the :data:`Grid` ``grid`` containing x: its vertices (d+1, d) as
    grid indices, and their weights (d+1,)."""
    lo, step, npts = grid.lo, grid.step, grid.npts
    d = x.shape[0]
    cell = np.empty(d, dtype=np.int64)
    frac = np.empty(d)
    perm = np.empty(d, dtype=np.int64)
    locate(x, lo, step, npts, cell, frac, perm)
    for i in range(d):
        vertices[0, i] = cell[i]
    weights[0] = 1.0 - frac[perm[0]]
    for j in range(d):
        for i in range(d):
            vertices[j + 1, i] = vertices[j, i]
        vertices[j + 1, perm[j]] += 1
        weights[j + 1] = frac[perm[j]] - (frac[perm[j + 1]] if j + 1 < d else 0.0)


@_jit_inline
def pivot(base, perm, j):  # pragma: no cover - compiled
    """Freudenthal pivot: the Kuhn simplex across the facet opposite vertex j, in place.

    A simplex is (base cell ``base`` (d,), permutation ``perm`` (d,)) with vertices
    ``v_0 = base``, ``v_i = v_{i−1} + e_{perm[i−1]}``. Replacing vertex j:
    0 < j < d swaps perm[j−1] and perm[j]; j = 0 moves the base up along perm[0] and rotates
    perm left; j = d moves the base down along perm[d−1] and rotates perm right.
    """
    d = base.shape[0]
    if 0 < j < d:
        tmp = perm[j - 1]
        perm[j - 1] = perm[j]
        perm[j] = tmp
    elif j == 0:
        first = perm[0]
        base[first] += 1
        for i in range(d - 1):
            perm[i] = perm[i + 1]
        perm[d - 1] = first
    else:
        last = perm[d - 1]
        base[last] -= 1
        for i in range(d - 1, 0, -1):
            perm[i] = perm[i - 1]
        perm[0] = last


@_jit_inline
def simplex_vertices(base, perm, out):  # pragma: no cover - compiled
    """Vertices (d+1, d) of the Kuhn simplex (base, perm)."""
    d = base.shape[0]
    for i in range(d):
        out[0, i] = base[i]
    for j in range(d):
        for i in range(d):
            out[j + 1, i] = out[j, i]
        out[j + 1, perm[j]] += 1


class KuhnGrid:
    """Vector values on a regular rectangular grid, interpolated on its Kuhn triangulation.

    ``lo``, ``hi`` (d,) are the grid's corners and ``npts`` (d,) its number of points per axis
    (≥ 2); ``values`` has shape (*npts, m), C order. Queries outside the grid are clamped to
    its boundary. Interpolation is exact for affine functions and second-order accurate.
    """

    def __init__(self, lo, hi, npts, values: np.ndarray) -> None:
        self.lo = np.asarray(lo, dtype=np.float64)
        self.hi = np.asarray(hi, dtype=np.float64)
        self.npts = np.asarray(npts, dtype=np.int64)
        d = self.lo.size
        if self.hi.shape != (d,) or self.npts.shape != (d,):
            raise ValueError("lo, hi and npts must have the same length d")
        if np.any(self.npts < 2) or np.any(self.hi <= self.lo):
            raise ValueError("every axis needs npts >= 2 and hi > lo")
        values = np.asarray(values, dtype=np.float64)
        if values.shape[:d] != tuple(self.npts):
            raise ValueError(
                f"values must have shape {(*self.npts.tolist(), 'm')}, got {values.shape}"
            )
        self.m = 1 if values.ndim == d else int(values.shape[d])
        self.values = np.ascontiguousarray(values.reshape(-1, self.m))
        self.step = (self.hi - self.lo) / (self.npts - 1)
        strides = np.ones(d, dtype=np.int64)
        for i in range(d - 2, -1, -1):
            strides[i] = strides[i + 1] * self.npts[i + 1]
        self.strides = strides

    def tables(self) -> Grid:
        """The arrays the compiled interpolation reads, by name."""
        return Grid(self.lo, self.step, self.npts, self.strides, self.values)

    @property
    def dim(self) -> int:
        """Number of grid axes d."""
        return int(self.lo.size)

    def axes(self) -> list[np.ndarray]:
        """The grid coordinates along each axis."""
        return [
            np.linspace(a, b, int(n)) for a, b, n in zip(self.lo, self.hi, self.npts, strict=True)
        ]

    def points(self) -> np.ndarray:
        """Every grid point, shape (prod(npts), d), in the order of the values."""
        mesh = np.meshgrid(*self.axes(), indexing="ij")
        return np.stack([g.ravel() for g in mesh], axis=-1)

    def __call__(self, x: np.ndarray) -> np.ndarray:
        """Interpolated values at points (d,) → (m,) or (n, d) → (n, m)."""
        x = np.asarray(x, dtype=np.float64)
        single = x.ndim == 1
        pts = np.ascontiguousarray(x[None] if single else x)
        if pts.ndim != 2 or pts.shape[1] != self.dim:
            raise ValueError(f"query points must have shape ({self.dim},) or (n, {self.dim})")
        out = np.empty((pts.shape[0], self.m))
        interp_batch(self.tables(), pts, out)
        return out[0] if single else out

    def simplex(self, x: np.ndarray) -> tuple[np.ndarray, np.ndarray]:
        """Grid-index vertices (d+1, d) and barycentric weights (d+1,) of the simplex of x."""
        x = np.asarray(x, dtype=np.float64)
        vertices = np.empty((self.dim + 1, self.dim), dtype=np.int64)
        weights = np.empty(self.dim + 1)
        simplex_weights(self.tables(), x, vertices, weights)
        return vertices, weights

    @classmethod
    def from_function(cls, fn, lo, hi, npts) -> KuhnGrid:
        """Tabulate ``fn(points (n, d)) -> (n, m)`` on the grid."""
        tmp = cls(lo, hi, npts, np.zeros((*np.asarray(npts), 1)))
        vals = np.asarray(fn(tmp.points()), dtype=np.float64)
        vals = vals.reshape(*tmp.npts.tolist(), -1)
        return cls(lo, hi, npts, vals)

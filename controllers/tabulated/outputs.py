"""The outputs the simplex search compares with its target: the prediction map, or an affine map.

The search evaluates ``evaluate(ctx, u, out)`` at the vertices of its simplices. A context is
one fixed tuple layout (so everything compiles once and is cached): its first entry selects
the model, ``AFFINE`` (y = A u + b, for tests and users) or ``MAP`` (the tabulated prediction of
the quadrotor, with its error correction and output weights, see :func:`map_context`).
"""

from __future__ import annotations

import numpy as np

from controllers.tabulated.kuhn import interp_point
from quad_env.jit import njit as _jit

AFFINE, MAP = 0, 1

#: Positions in a context of the per-decision arrays the controller writes.
STATE, EPS, WEIGHT = 19, 20, 21


@_jit
def _affine_outputs(ctx, u, out):  # pragma: no cover - compiled
    a = ctx[1]
    b = ctx[2]
    for r in range(a.shape[0]):
        s = b[r]
        for c in range(a.shape[1]):
            s += a[r, c] * u[c]
        out[r] = s


@_jit
def _map_outputs(ctx, u, out):  # pragma: no cover - compiled
    """out = W (P_y p(x_k, u) − ε̄) with y = [Ω_{k+1}, v_z^{k+1}] read from the tables."""
    (
        _kind,
        _a,
        _b,
        r_lo,
        r_step,
        r_n,
        r_str,
        r_val,
        v_lo,
        v_step,
        v_n,
        v_str,
        v_val,
        m_lo,
        m_step,
        m_n,
        m_str,
        m_val,
        wrench,
        xs,
        eps,
        weight,
        q6,
        o6,
        c6,
        f6,
        p6,
        q2,
        o1,
        c2,
        f2,
        p2,
        ueff,
    ) = ctx
    use_motor = xs[9] > 0.5
    for i in range(4):
        if use_motor:
            q2[0] = xs[5 + i]
            q2[1] = u[i]
            interp_point(q2, m_lo, m_step, m_n, m_str, m_val, o1, c2, f2, p2)
            ueff[i] = o1[0]
        else:
            ueff[i] = u[i]
    for r in range(4):
        s = 0.0
        for i in range(4):
            s += wrench[r, i] * ueff[i]
        if r == 0:
            q2[1] = s
        else:
            q6[2 + r] = s
    q6[0] = xs[0]
    q6[1] = xs[1]
    q6[2] = xs[2]
    interp_point(q6, r_lo, r_step, r_n, r_str, r_val, o6, c6, f6, p6)
    q2[0] = xs[4]
    interp_point(q2, v_lo, v_step, v_n, v_str, v_val, o1, c2, f2, p2)
    for j in range(3):
        out[j] = weight[j] * (o6[j] - eps[j])
    out[3] = weight[3] * (xs[3] + o1[0] - eps[3])


@_jit
def evaluate(ctx, u, out):  # pragma: no cover - compiled
    """The outputs at input u (d,) into out (m,)."""
    if ctx[0][0] == AFFINE:
        _affine_outputs(ctx, u, out)
    else:
        _map_outputs(ctx, u, out)


def _tables(grids) -> list[np.ndarray]:
    out: list[np.ndarray] = []
    for g in grids:
        out += [g.lo, g.step, g.npts, g.strides, g.values]
    return out


def _work() -> tuple:
    i64 = np.int64
    return (
        np.zeros(6),
        np.zeros(6),
        np.zeros(6, i64),
        np.zeros(6),
        np.zeros(6, i64),
        np.zeros(2),
        np.zeros(1),
        np.zeros(2, i64),
        np.zeros(2),
        np.zeros(2, i64),
        np.zeros(4),
    )


def map_context(pmap, eps: np.ndarray, weights: np.ndarray) -> tuple:
    """Context of a :class:`PredictionMap`; ``eps`` (4,) is read at every call (shared)."""
    motor = pmap.motor if pmap.motor is not None else pmap.vertical  # stand-in, unused
    xs = np.zeros(10)
    xs[9] = 1.0 if pmap.motor is not None else 0.0
    return (
        np.array([MAP]),
        np.zeros((1, 1)),
        np.zeros(1),
        *_tables((pmap.rotation, pmap.vertical, motor)),
        pmap.wrench_matrix,
        xs,
        eps,
        np.asarray(weights, dtype=float),
        *_work(),
    )


_DUMMY: list[np.ndarray] = []


def affine_context(a: np.ndarray, b: np.ndarray) -> tuple:
    """Context of the affine map y = A u + b."""
    if not _DUMMY:  # tables of the unused map branch, made once
        from controllers.tabulated.kuhn import KuhnGrid

        g2 = KuhnGrid([0.0, 0.0], [1.0, 1.0], [2, 2], np.zeros((2, 2, 1)))
        g6 = KuhnGrid([0.0] * 6, [1.0] * 6, [2] * 6, np.zeros((2,) * 6 + (1,)))
        _DUMMY.extend(_tables((g6, g2, g2)))
    return (
        np.array([AFFINE]),
        np.ascontiguousarray(a, dtype=float),
        np.ascontiguousarray(b, dtype=float),
        *_DUMMY,
        np.zeros((4, 4)),
        np.zeros(10),
        np.zeros(4),
        np.ones(4),
        *_work(),
    )

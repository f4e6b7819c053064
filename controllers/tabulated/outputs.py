"""The output model the simplex search reads: the prediction map, or an affine map, as one context.

The search evaluates ``evaluate(ctx, u, out)`` at the vertices of its simplices. A context is
a :class:`Context` (a named tuple, so the compiled code reads its fields by name and compiles
once for both kinds): ``kind`` selects ``AFFINE`` (y = A u + b, for tests and users) or
``MAP`` (the tabulated prediction of the quadrotor with its error correction and output
weights, :func:`controllers.tabulated.prediction_map.map_outputs`).

The context's type and its flat form for the Python boundary are in :mod:`context`.
"""

from __future__ import annotations

import numpy as np

from controllers.tabulated.context import Context, flatten, unflatten
from controllers.tabulated.kuhn import Grid
from controllers.tabulated.observer import X_SIZE
from controllers.tabulated.prediction_map import map_outputs
from quad_env.infra.jit import njit_inline as _jit_inline

__all__ = [
    "AFFINE",
    "MAP",
    "Context",
    "affine_context",
    "evaluate",
    "flatten",
    "map_context",
    "unflatten",
]

AFFINE, MAP = 0, 1


@_jit_inline
def _affine_outputs(ctx, u, out):  # pragma: no cover - compiled
    a = ctx.a
    b = ctx.b
    for r in range(a.shape[0]):
        s = b[r]
        for c in range(a.shape[1]):
            s += a[r, c] * u[c]
        out[r] = s


@_jit_inline
def evaluate(ctx, u, out):  # pragma: no cover - compiled
    """The outputs at input u (d,) into out (m,)."""
    if ctx.kind == AFFINE:
        _affine_outputs(ctx, u, out)
    else:
        map_outputs(ctx, u, out)


def map_context(pmap, eps: np.ndarray, weights: np.ndarray) -> Context:
    """Context of a :class:`PredictionMap`; ``eps`` (4,) is read at every call (shared)."""
    use_motor = pmap.motor is not None
    motor = pmap.motor if use_motor else pmap.vertical  # typed like a table, never read
    return Context(
        MAP,
        np.zeros((1, 1)),
        np.zeros(1),
        pmap.rotation.tables(),
        pmap.vertical.tables(),
        motor.tables(),
        use_motor,
        pmap.wrench_matrix,
        np.zeros(X_SIZE),
        eps,
        np.asarray(weights, dtype=float),
        None,
    )


_UNUSED: list[Grid] = []


def affine_context(a: np.ndarray, b: np.ndarray) -> Context:
    """Context of the affine map y = A u + b."""
    if not _UNUSED:  # tables of the map branch (never read), made once
        from controllers.tabulated.kuhn import KuhnGrid

        two = KuhnGrid([0.0, 0.0], [1.0, 1.0], [2, 2], np.zeros((2, 2, 1)))
        six = KuhnGrid([0.0] * 6, [1.0] * 6, [2] * 6, np.zeros((2,) * 6 + (1,)))
        _UNUSED.extend([six.tables(), two.tables()])
    g6, g2 = _UNUSED
    return Context(
        AFFINE,
        np.ascontiguousarray(a, dtype=float),
        np.ascontiguousarray(b, dtype=float),
        g6,
        g2,
        g2,
        False,
        np.zeros((4, 4)),
        np.zeros(X_SIZE),
        np.zeros(4),
        np.ones(4),
        None,
    )

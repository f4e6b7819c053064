"""The output model the simplex search reads: the prediction map, or an affine map, as one context.

The search evaluates ``evaluate(ctx, u, out)`` at the vertices of its simplices. A context is
a :class:`Context` (a named tuple, so the compiled code reads its fields by name and compiles
once for both kinds): ``kind`` selects ``AFFINE`` (y = A u + b, for tests and users) or
``MAP`` (the tabulated prediction of the quadrotor with its error correction and output
weights, :func:`controllers.tabulated.prediction_map.map_outputs`).

The context's type and its packed form for the Python boundary are in :mod:`context`:
:func:`map_model` and :func:`affine_model` build the packed model of each kind.
"""

from __future__ import annotations

import numpy as np

from controllers.tabulated.context import Context, PackedModel, pack, unpack
from controllers.tabulated.kuhn import Grid
from controllers.tabulated.prediction_map import map_outputs
from quad_env.infra.jit import njit_inline as _jit_inline

__all__ = [
    "AFFINE",
    "MAP",
    "Context",
    "PackedModel",
    "affine_model",
    "evaluate",
    "map_model",
    "unpack",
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


def map_model(pmap) -> PackedModel:
    """The packed model of a :class:`PredictionMap`, made once per map: its tables then live
    in the packed buffer (the map's grids read views of it, so memory is not doubled)."""
    model = getattr(pmap, "_packed", None)
    if model is not None:
        return model
    use_motor = pmap.motor is not None
    motor = pmap.motor.tables() if use_motor else no_table(2)
    model = pack(
        Context(
            MAP,
            np.zeros((1, 1)),
            np.zeros(1),
            pmap.rotation.tables(),
            pmap.vertical.tables(),
            motor,
            use_motor,
            pmap.wrench_matrix,
            None,
            None,
            None,
            None,
        )
    )
    names = ("rotation", "vertical") + (("motor",) if use_motor else ())
    for name in names:  # the grids' values become views of the packed copy
        getattr(pmap, name).values = model.view(f"{name}.values")
    pmap._packed = model
    return model


def no_table(dim: int) -> Grid:
    """The tables of a model that has none (an affine map; a map without a motor table):
    ``dim`` axes and no values (packed in a few bytes; the compiled code never reads them)."""
    lo, step = np.zeros(dim), np.ones(dim)
    return Grid(lo, step, np.ones(dim, np.int64), np.zeros(dim, np.int64), np.zeros((0, 1)))


def affine_model(a: np.ndarray, b: np.ndarray) -> PackedModel:
    """The packed model of the affine map y = A u + b (it has no tables)."""
    a = np.ascontiguousarray(a, dtype=float)
    b = np.ascontiguousarray(b, dtype=float)
    empty6, empty2, wrench = no_table(6), no_table(2), np.zeros((4, 4))
    return pack(
        Context(AFFINE, a, b, empty6, empty2, empty2, False, wrench, None, None, None, None)
    )

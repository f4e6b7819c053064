"""The context of one output evaluation: named fields when compiled, a flat tuple across calls.

Across the Python boundary a context travels flat (:func:`flatten`: a plain tuple of
arrays) and the compiled entry points rebuild it (:func:`unflatten`): numba recognises a
flat tuple of arrays at a call with less work than nested named tuples, work the paper's
bounded decision time cannot spare (and it unboxes every array passed, so the scratch is
made inside). :data:`FLAT_SIZE` and the order live here only.
"""

from __future__ import annotations

from collections import namedtuple

import numpy as np

from controllers.tabulated.kuhn import Grid
from quad_env.infra.jit import njit as _jit

#: What one evaluation of the outputs reads and writes.
#:
#: ``kind`` AFFINE or MAP; ``a`` (m, d), ``b`` (m,) the affine map; ``rotation``,
#: ``vertical``, ``motor`` the map's tables (:class:`kuhn.Grid`); ``use_motor`` whether the
#: prediction goes through the motor table; ``wrench`` ω_max² M (4, 4) of eq. (2); ``xs`` the
#: measured outputs (:mod:`observer`); ``eps`` ε̄ (4,); ``weight`` W (4,); ``work`` scratch
#: (:class:`Work`; None outside compiled code).
Context = namedtuple(
    "Context",
    "kind a b rotation vertical motor use_motor wrench xs eps weight work",
)

#: Scratch of the interpolation of the 6-D rotation table (query, output, cell, fraction,
#: permutation) and the motors' effective inputs; made by :func:`unflatten`, not passed.
Work = namedtuple("Work", "q6 o6 c6 f6 p6 ueff")


def flatten(ctx: Context) -> tuple:
    """The context as a flat tuple of arrays (the order :func:`unflatten` reads); its
    ``work`` is not part of it (each compiled entry makes its own)."""
    flat: list[np.ndarray] = [np.array([ctx.kind], dtype=np.int64), ctx.a, ctx.b]
    for grid in (ctx.rotation, ctx.vertical, ctx.motor):
        flat.extend(grid)
    flat += [np.array([1.0 if ctx.use_motor else 0.0]), ctx.wrench, ctx.xs, ctx.eps, ctx.weight]
    assert len(flat) == FLAT_SIZE
    return tuple(flat)


#: Entries of a flat context.
FLAT_SIZE = 3 + 3 * 5 + 5


@_jit
def unflatten(flat):  # pragma: no cover - compiled
    """The :class:`Context` of a flat tuple made by :func:`flatten`, with fresh scratch
    (allocating it here costs less than passing it in: numba unboxes every array passed)."""
    i64 = np.int64
    return Context(
        flat[0][0],
        flat[1],
        flat[2],
        Grid(flat[3], flat[4], flat[5], flat[6], flat[7]),
        Grid(flat[8], flat[9], flat[10], flat[11], flat[12]),
        Grid(flat[13], flat[14], flat[15], flat[16], flat[17]),
        flat[18][0] > 0.5,
        flat[19],
        flat[20],
        flat[21],
        flat[22],
        Work(
            np.empty(6),
            np.empty(3),  # Ω_{k+1} only: the rotation table's e_R outputs are not read
            np.empty(6, i64), np.empty(6), np.empty(6, i64), np.empty(4),
        ),
    )  # fmt: skip

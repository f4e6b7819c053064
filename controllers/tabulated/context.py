"""The context of one output evaluation: named fields when compiled, one packed model across calls.

The immutable part of a context, the output model (the prediction map's three tables and
the rotor mixing, or an affine map), is packed once into a :class:`PackedModel`: one float
buffer and one int64 buffer whose header says where each array lies. Across the Python
boundary only those two arrays travel (numba unboxes each array passed, so two cost less
than a tuple of two dozen); the compiled entry points rebuild the named :class:`Context` from
them as views (:func:`unpack`), with the per-row parts (outputs ``xs``, adaptation ``eps``,
weights) and fresh scratch. The layout lives here only.
"""

from __future__ import annotations

from collections import namedtuple
from dataclasses import dataclass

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
#: permutation) and the motors' effective inputs; made by :func:`unpack`, not passed.
Work = namedtuple("Work", "q6 o6 c6 f6 p6 ueff")

#: The packed float arrays, in order: a, b, then (lo, step, values) of the rotation,
#: vertical and motor tables, then wrench; the int arrays: (npts, strides) of each table.
_TABLES = ("rotation", "vertical", "motor")
REALS = ("a", "b", *(f"{g}.{f}" for g in _TABLES for f in ("lo", "step", "values")), "wrench")
INTS = tuple(f"{g}.{f}" for g in _TABLES for f in ("npts", "strides"))
#: Header of the int part: kind, use_motor, where the float part starts in the buffer, then
#: (offset, rows, columns) of each float array (columns 0: one-dimensional) and (offset,
#: length) of each int array.
H_KIND, H_USE_MOTOR, H_SPLIT, H_REALS = 0, 1, 2, 3
H_INTS = H_REALS + 3 * len(REALS)
HEADER = H_INTS + 2 * len(INTS)


@dataclass(frozen=True)
class PackedModel:
    """An output model as the compiled code reads it: one read-only int64 ``buffer`` (one
    argument of the compiled entry points) holding the int part (header first) and then the
    float64 values' bits, laid out by :data:`REALS`, :data:`INTS` and the ``H_*`` slots."""

    buffer: np.ndarray

    @property
    def ints(self) -> np.ndarray:
        """The int part, header first (a view)."""
        return self.buffer[: self.buffer[H_SPLIT]]

    @property
    def reals(self) -> np.ndarray:
        """The float64 values (a view)."""
        return self.buffer[self.buffer[H_SPLIT] :].view(np.float64)

    @property
    def nbytes(self) -> int:
        """Memory of the model, bytes."""
        return int(self.buffer.nbytes)

    def view(self, name: str) -> np.ndarray:
        """The packed array ``name`` of :data:`REALS` (a view, read-only)."""
        k = REALS.index(name)
        off, rows, cols = self.ints[H_REALS + 3 * k : H_REALS + 3 * k + 3]
        flat = self.reals[off : off + rows * max(cols, 1)]
        return flat.reshape(rows, cols) if cols else flat


def pack(ctx: Context) -> PackedModel:
    """The immutable part of ``ctx`` (every field but ``xs``, ``eps``, ``weight``, ``work``)
    packed into two buffers, once; the packed buffers are read-only."""
    grids = (ctx.rotation, ctx.vertical, ctx.motor)
    reals = [ctx.a, ctx.b] + [arr for g in grids for arr in (g.lo, g.step, g.values)] + [ctx.wrench]
    ints = [arr for g in grids for arr in (g.npts, g.strides)]
    header = np.zeros(HEADER, dtype=np.int64)
    header[H_KIND], header[H_USE_MOTOR] = int(ctx.kind), int(bool(ctx.use_motor))
    off = 0
    for k, arr in enumerate(reals):
        arr = np.asarray(arr, dtype=np.float64)
        header[H_REALS + 3 * k : H_REALS + 3 * k + 3] = (
            off, arr.shape[0], arr.shape[1] if arr.ndim == 2 else 0
        )  # fmt: skip
        off += arr.size
    buffer = np.empty(off)
    for k, arr in enumerate(reals):
        start = header[H_REALS + 3 * k]
        buffer[start : start + np.size(arr)] = np.ravel(arr)
    pos = HEADER
    for k, arr in enumerate(ints):
        header[H_INTS + 2 * k : H_INTS + 2 * k + 2] = pos, np.size(arr)
        pos += np.size(arr)
    header[H_SPLIT] = pos
    packed = np.concatenate(
        [header] + [np.asarray(a, dtype=np.int64).ravel() for a in ints] + [buffer.view(np.int64)]
    )
    packed.flags.writeable = False
    return PackedModel(packed)


@_jit
def split(buffer):  # pragma: no cover - compiled
    """The float part and the int part of a packed model's ``buffer`` (views)."""
    n = buffer[H_SPLIT]
    return buffer[n:].view(np.float64), buffer[:n]


@_jit
def _real1(reals, ints, k):  # pragma: no cover - compiled
    h = H_REALS + 3 * k
    return reals[ints[h] : ints[h] + ints[h + 1]]


@_jit
def _real2(reals, ints, k):  # pragma: no cover - compiled
    h = H_REALS + 3 * k
    rows, cols = ints[h + 1], ints[h + 2]
    return reals[ints[h] : ints[h] + rows * cols].reshape((rows, cols))


@_jit
def _int1(ints, k):  # pragma: no cover - compiled
    h = H_INTS + 2 * k
    return ints[ints[h] : ints[h] + ints[h + 1]]


@_jit
def _grid(reals, ints, g):  # pragma: no cover - compiled
    return Grid(
        _real1(reals, ints, 2 + 3 * g),
        _real1(reals, ints, 3 + 3 * g),
        _int1(ints, 2 * g),
        _int1(ints, 2 * g + 1),
        _real2(reals, ints, 4 + 3 * g),
    )


@_jit
def unpack(reals, ints, xs, eps, weight):  # pragma: no cover - compiled
    """The :class:`Context` of a :func:`pack`-ed model (views of its buffers) with the
    per-row ``xs``, ``eps`` and ``weight`` and fresh scratch (allocating it here costs less
    than passing it in)."""
    i64 = np.int64
    return Context(
        ints[H_KIND],
        _real2(reals, ints, 0),
        _real1(reals, ints, 1),
        _grid(reals, ints, 0),
        _grid(reals, ints, 1),
        _grid(reals, ints, 2),
        ints[H_USE_MOTOR] > 0,
        _real2(reals, ints, 11),
        xs,
        eps,
        weight,
        Work(
            np.empty(6),
            np.empty(3),  # Ω_{k+1} only: the rotation table's e_R outputs are not read
            np.empty(6, i64), np.empty(6), np.empty(6, i64), np.empty(4),
        ),
    )  # fmt: skip

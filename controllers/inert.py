"""Pickles read as inert records: every class or function a pickle names is recorded, none
is imported or called, so reading one runs no code from it.

:class:`InertReader` resolves only NumPy's dtype and an empty-array stand-in for its array
builder (arrays are then filled from the pickle's bytes); any other name becomes a fresh
subclass of :class:`Inert`, whose instances keep the arguments they were "called" with and
the state they were given.
This is the restriction of ``find_class`` the ``pickle`` documentation recommends, taken to
the end: a reader of the records then picks the arrays it needs out of them.
"""

from __future__ import annotations

import pickle
from typing import Any

import numpy as np


class Inert:
    """A class or function a pickle names, as a record: never called, never imported."""

    name = "?"
    args: tuple[Any, ...]
    state: Any
    items: dict[Any, Any]
    appended: list[Any]

    def __new__(cls, *args: Any, **kwargs: Any) -> Inert:
        self = object.__new__(cls)
        self.args, self.state, self.items, self.appended = args, None, {}, []
        return self

    def __init__(self, *args: Any, **kwargs: Any) -> None:
        pass

    def __call__(self, *args: Any, **kwargs: Any) -> Inert:
        return type(self)(*args)

    def __setstate__(self, state: Any) -> None:
        self.state = state

    def __setitem__(self, key: Any, value: Any) -> None:
        self.items[key] = value

    def append(self, value: Any) -> None:
        self.appended.append(value)

    def extend(self, values: Any) -> None:
        self.appended.extend(values)

    def __repr__(self) -> str:
        return f"<inert {self.name}>"


class InertReader(pickle.Unpickler):
    """Reads any pickle into :class:`Inert` records; only NumPy's array and dtype builders
    are resolved, and those only in the form that builds an array from the pickle's own
    bytes: the array pickle's ``_reconstruct(ndarray, shape, dtype)`` gives an empty array
    whatever it is asked (its state then sets shape, dtype and data, which must fit the
    bytes), and ``ndarray`` itself is a mere record, so nothing can allocate more memory than
    the file holds."""

    def find_class(self, module: str, name: str) -> Any:
        if module in ("numpy._core.multiarray", "numpy.core.multiarray") and name == "_reconstruct":
            return _empty_array
        if (module, name) == ("numpy", "dtype"):
            return np.dtype
        return type("Inert", (Inert,), {"name": f"{module}.{name}"})

    def persistent_load(self, pid: Any) -> Any:
        return Inert(pid)


def _empty_array(*args: Any) -> np.ndarray:
    """NumPy's array pickle starts from ``_reconstruct(ndarray, (0,), b"b")``; its
    ``__setstate__`` then gives the shape, dtype and bytes."""
    return np.empty(0, dtype=np.uint8)


def recorded_state(obj: Any) -> dict[str, Any]:
    state = obj.state if isinstance(obj, Inert) else None
    if isinstance(state, tuple):  # (dict, slots) from an object with __slots__
        state = next((s for s in state if isinstance(s, dict)), None)
    if not isinstance(state, dict):
        raise ValueError(f"no recorded state in {obj!r}")
    return state

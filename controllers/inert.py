"""Pickles read as inert records: every class or function a pickle names is recorded, none
is imported or called, so reading one runs no code from it.

:class:`InertReader` resolves only NumPy's array and dtype builders (they build arrays from
bytes and run nothing else); any other name becomes a fresh subclass of :class:`Inert`,
whose instances keep the arguments they were "called" with and the state they were given.
This is the restriction of ``find_class`` the ``pickle`` documentation recommends, taken to
the end: a reader of the records then picks the arrays it needs out of them.
"""

from __future__ import annotations

import pickle
from typing import Any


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
    are resolved (they build arrays from bytes and run nothing else)."""

    REAL = frozenset(
        {
            ("numpy._core.multiarray", "_reconstruct"),
            ("numpy.core.multiarray", "_reconstruct"),
            ("numpy", "ndarray"),
            ("numpy", "dtype"),
        }
    )

    def find_class(self, module: str, name: str) -> Any:
        if (module, name) in self.REAL:
            return super().find_class(module, name)
        return type("Inert", (Inert,), {"name": f"{module}.{name}"})

    def persistent_load(self, pid: Any) -> Any:
        return Inert(pid)


def recorded_state(obj: Any) -> dict[str, Any]:
    state = obj.state if isinstance(obj, Inert) else None
    if isinstance(state, tuple):  # (dict, slots) from an object with __slots__
        state = next((s for s in state if isinstance(s, dict)), None)
    if not isinstance(state, dict):
        raise ValueError(f"no recorded state in {obj!r}")
    return state
